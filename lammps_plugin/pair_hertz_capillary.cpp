/* ----------------------------------------------------------------------
   wetgran - pair style hertz/capillary
------------------------------------------------------------------------- */

#include "pair_hertz_capillary.h"

#include "fix_bridge_store.h"
#include "fix_flip_remap.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "memory.h"
#include "modify.h"
#include "neigh_list.h"
#include "neighbor.h"

#include <algorithm>
#include <cmath>
#include <cstring>

using namespace LAMMPS_NS;
using Wetgran::BridgeEvent;
using Wetgran::Exponent;

static constexpr const char *STORE_ID = "HERTZ_CAPILLARY_BRIDGES";
static constexpr const char *FLIP_ID = "HERTZ_CAPILLARY_FLIP_REMAP";
static constexpr const char *PAIR_STYLE = "hertz/capillary";

/* ---------------------------------------------------------------------- */

PairHertzCapillary::PairHertzCapillary(LAMMPS *lmp) :
    Pair(lmp), exponent(1.5), hardness(nullptr), fcap(nullptr),
    ecap(nullptr), scrit(nullptr), cut(nullptr), flip_remap(true), check_radius_every_step(false),
    store(nullptr), maxoverlap(0.0), kernel{nullptr, nullptr},
    kernel_stale(true), isa(Wetgran::Isa::BASELINE)
{
  single_enable = 1;
  restartinfo = 1;
  finitecutflag = 1;
  writedata = 1;

  // ghost pairs are tallied with weight 1/2 by ev_tally(), never via f.r
  no_virial_fdotr_compute = 1;

  track_events = false;
  atomevent = nullptr;
  maxevent = 0;

  newton_list = false;

  nextra = NEXTRA;
  pvector = new double[nextra];
  for (int k = 0; k < nextra; k++) pvector[k] = 0.0;
}

/* ---------------------------------------------------------------------- */

PairHertzCapillary::~PairHertzCapillary()
{
  delete[] pvector;
  memory->destroy(atomevent);
  if (allocated) {
    memory->destroy(setflag);
    memory->destroy(cutsq);
    memory->destroy(hardness);
    memory->destroy(fcap);
    memory->destroy(ecap);
    memory->destroy(scrit);
    memory->destroy(cut);
  }
  if (store && !store_id.empty() && modify->get_fix_by_id(store_id)) modify->delete_fix(store_id);
  if (modify->get_fix_by_id(FLIP_ID)) modify->delete_fix(FLIP_ID);
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::allocate()
{
  allocated = 1;
  const int n = atom->ntypes + 1;
  memory->create(setflag, n, n, "pair:setflag");
  for (int i = 1; i < n; i++)
    for (int j = i; j < n; j++) setflag[i][j] = 0;
  memory->create(cutsq, n, n, "pair:cutsq");
  memory->create(hardness, n, n, "pair:hardness");
  memory->create(fcap, n, n, "pair:fcap");
  memory->create(ecap, n, n, "pair:ecap");
  memory->create(scrit, n, n, "pair:scrit");
  memory->create(cut, n, n, "pair:cut");
  // type pairs that pair_style hybrid maps to another style keep cutoff 0
  for (int i = 0; i < n; i++)
    for (int j = 0; j < n; j++) cut[i][j] = 0.0;
}

/* ----------------------------------------------------------------------
   pair_style hertz/capillary [exponent n] [flip_remap yes|no]
------------------------------------------------------------------------- */

void PairHertzCapillary::settings(int narg, char **arg)
{
  exponent = 1.5;
  flip_remap = true;
  int iarg = 0;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "exponent") == 0) {
      if (iarg + 2 > narg)
        error->all(FLERR,
                   "pair_style hertz/capillary: keyword 'exponent' needs a value, "
                   "e.g. 'pair_style hertz/capillary exponent 1.5'");
      exponent = utils::numeric(FLERR, arg[iarg + 1], false, lmp);
      if (!(exponent > 0.0))
        error->all(FLERR,
                   "pair_style hertz/capillary: exponent n = {} is out of range; it must be "
                   "> 0 (1.5 = Hertz, 0.5 = Eq. 3a of the paper)",
                   arg[iarg + 1]);
      iarg += 2;
    } else if (strcmp(arg[iarg], "flip_remap") == 0) {
      if (iarg + 2 > narg)
        error->all(FLERR,
                   "pair_style hertz/capillary: keyword 'flip_remap' needs a value, yes or no "
                   "(default yes)");
      flip_remap = utils::logical(FLERR, arg[iarg + 1], false, lmp) == 1;
      iarg += 2;
    } else
      error->all(FLERR,
                 "pair_style hertz/capillary: unknown argument '{}'; usage: "
                 "pair_style hertz/capillary [exponent n] [flip_remap yes|no] with n > 0",
                 arg[iarg]);
  }
}

/* ----------------------------------------------------------------------
   pair_coeff I J C Fc eps
------------------------------------------------------------------------- */

void PairHertzCapillary::coeff(int narg, char **arg)
{
  if (narg != 5)
    error->all(FLERR,
               "pair_coeff for hertz/capillary takes 5 arguments 'I J C Fc eps', got {}; "
               "e.g. 'pair_coeff * * 1000.0 1.0 0.01'",
               narg);
  if (!allocated) allocate();

  int ilo, ihi, jlo, jhi;
  utils::bounds(FLERR, arg[0], 1, atom->ntypes, ilo, ihi, error);
  utils::bounds(FLERR, arg[1], 1, atom->ntypes, jlo, jhi, error);

  const double c_one = utils::numeric(FLERR, arg[2], false, lmp);
  const double fc_one = utils::numeric(FLERR, arg[3], false, lmp);
  const double eps_one = utils::numeric(FLERR, arg[4], false, lmp);

  check_coefficients(c_one, fc_one, eps_one, "pair_coeff hertz/capillary:", arg + 2);

  int count = 0;
  for (int i = ilo; i <= ihi; i++) {
    for (int j = std::max(jlo, i); j <= jhi; j++) {
      hardness[i][j] = c_one;
      fcap[i][j] = fc_one;
      ecap[i][j] = eps_one;
      setflag[i][j] = 1;
      count++;
    }
  }
  if (count == 0)
    error->all(FLERR, "pair_coeff hertz/capillary: no type pair matches '{} {}'", arg[0], arg[1]);
}

/* ----------------------------------------------------------------------
   C >= 0, Fc >= 0, eps >= 0 (pair_coeff, and the values fix adapt sets);
   where: the start of the error message; text: the values as given
   (pair_coeff's arguments), else they are printed as numbers
------------------------------------------------------------------------- */

void PairHertzCapillary::check_coefficients(double c, double fc, double eps,
                                            const std::string &where, char **text) const
{
  auto shown = [text](int k, double value) {
    return text ? std::string(text[k]) : fmt::format("{}", value);
  };
  if (!(c >= 0.0))
    error->all(FLERR,
               "{} hardness C = {} is out of range; it must be >= 0 (0: bridges only, no "
               "repulsion from this style, e.g. under pair_style hybrid/overlay with granular)",
               where, shown(0, c));
  if (!(fc >= 0.0))
    error->all(FLERR,
               "{} bridge force Fc = {} is out of range; it must be >= 0 (0 switches bridges "
               "off)",
               where, shown(1, fc));
  if (!(eps >= 0.0))
    error->all(FLERR,
               "{} rupture energy eps = {} is out of range; it must be >= 0 (0 switches "
               "bridges off)",
               where, shown(2, eps));
}

/* ----------------------------------------------------------------------
   which hertz/capillary this is: 1 for a plain pair style or the first
   hertz/capillary of a pair style hybrid, k for its k-th one
------------------------------------------------------------------------- */

int PairHertzCapillary::instance_index() const
{
  if (force->pair == this) return 1;
  // Force::pair_match() returns the only match for any nsub: stop at a repeat
  Pair *previous = nullptr;
  for (int k = 1;; k++) {
    Pair *p = force->pair_match(PAIR_STYLE, 1, k);
    if (p == nullptr || p == previous) break;
    if (p == this) return k;
    previous = p;
  }
  return 1;
}

/* ----------------------------------------------------------------------
   ID of the bridge store of instance k: the first keeps the plain ID (read
   back by restart files), the k-th appends _k
------------------------------------------------------------------------- */

std::string PairHertzCapillary::store_name(int k)
{
  return k <= 1 ? std::string(STORE_ID) : fmt::format("{}_{}", STORE_ID, k);
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::init_style()
{
  if (!atom->radius_flag)
    error->all(FLERR,
               "Pair style hertz/capillary requires per-atom radius: use 'atom_style sphere' "
               "(or an atom style with a radius attribute)");
  if (atom->tag_enable == 0)
    error->all(FLERR, "Pair style hertz/capillary requires atom IDs ('atom_modify id yes')");

  // newton off: a half list with newton off, every pair with an owned atom
  // is visited on that atom's rank, which keeps the bridges of its owned
  // atoms.  newton on: a half list with newton on, each pair once; forces
  // on ghosts go back with LAMMPS's reverse comm, bridge events of ghosts
  // with our own (send_ghost_events)

  newton_list = force->newton_pair != 0;
  if (newton_list)
    neighbor->add_request(this);
  else
    neighbor->add_request(this, NeighConst::REQ_NEWTON_OFF);

  // one bridge store per instance: a second hertz/capillary of a pair style
  // hybrid keeps its own bridges, never the first one's
  if (!store) {
    store_id = store_name(instance_index());
    store = dynamic_cast<FixBridgeStore *>(modify->get_fix_by_id(store_id));
    if (!store)
      store = dynamic_cast<FixBridgeStore *>(
          modify->add_fix(fmt::format("{} all {}", store_id, FixBridgeStore::STYLE)));
    if (!store) error->all(FLERR, "Pair style hertz/capillary could not create its bridge store");
  }

  // exact Lees-Edwards velocity remap at the box flips of fix deform (see
  // fix_flip_remap.h), unless the user defined fix flip/remap already or
  // switched the correction off
  const bool have_flip = !modify->get_fix_by_style(std::string("^") + FixFlipRemap::STYLE).empty();
  if (flip_remap && !have_flip)
    modify->add_fix(fmt::format("{} all {}", FLIP_ID, FixFlipRemap::STYLE));
  else if (!flip_remap && modify->get_fix_by_id(FLIP_ID))
    modify->delete_fix(FLIP_ID);

  for (int i = 1; i <= atom->ntypes; i++)
    if (!setflag[i][i])
      error->all(FLERR,
                 "pair_coeff hertz/capillary: coefficients for type pair {} {} are not set; "
                 "add 'pair_coeff {} {} C Fc eps'",
                 i, i, i, i);

  compute_maxrad();
  store->lost_warned = false;
  store->flags_build = -1;
  kernel_stale = true;
}

/* ----------------------------------------------------------------------
   largest radius per type sets the type-pair cutoff: of the atoms now and
   of those that fix pour and fix deposit will insert (as LAMMPS's granular
   styles do); types without either fall back to the largest radius overall
------------------------------------------------------------------------- */

void PairHertzCapillary::compute_maxrad()
{
  const int ntypes = atom->ntypes;
  std::vector<double> local(ntypes + 1, 0.0);
  for (const char *style : {"^pour", "^deposit"})
    for (auto *ifix : modify->get_fix_by_style(style))
      for (int i = 1; i <= ntypes; i++) {
        int itype = i;
        const auto *rad = static_cast<const double *>(ifix->extract("radius", itype));
        if (rad) local[i] = std::max(local[i], *rad);
      }
  const double *radius = atom->radius;
  const int *type = atom->type;
  for (int i = 0; i < atom->nlocal; i++) local[type[i]] = std::max(local[type[i]], radius[i]);
  maxrad.assign(ntypes + 1, 0.0);
  MPI_Allreduce(local.data(), maxrad.data(), ntypes + 1, MPI_DOUBLE, MPI_MAX, world);
  const double biggest = *std::max_element(maxrad.begin(), maxrad.end());
  if (!(biggest > 0.0))
    error->all(FLERR,
               "Pair style hertz/capillary: no atom of types 1-{} has a radius > 0 and no fix "
               "pour or fix deposit inserts any, so the pair cutoff is unknown; create atoms "
               "with diameters > 0 (set type T diameter D) or define the insertion fix before "
               "the run",
               ntypes);
  for (int i = 1; i <= ntypes; i++)
    if (maxrad[i] == 0.0) maxrad[i] = biggest;

  // radii that fix adapt changes during the run are checked at every step
  check_radius_every_step = !modify->get_fix_by_style("^adapt").empty();
}

/* ----------------------------------------------------------------------
   the cutoff of a type pair covers R_I,max + R_J,max + s_c with the radii
   of the run's start: an owned atom that is larger now (fix adapt
   diameter, an insertion the style was not told of) could miss a pair, so
   the run stops.  Local: error->one
------------------------------------------------------------------------- */

void PairHertzCapillary::check_radii() const
{
  const double *radius = atom->radius;
  const int *type = atom->type;
  for (int i = 0; i < atom->nlocal; i++)
    if (radius[i] > maxrad[type[i]])
      error->one(FLERR,
                 "Pair style hertz/capillary: atom {} of type {} has radius {:.8g}, larger than "
                 "{:.8g}, the largest radius of type {} when the pair cutoff was set at the "
                 "start of the run (a pair within the bridge range could be missed); change "
                 "diameters only between runs (split the run into shorter ones), or insert "
                 "atoms with fix pour or fix deposit, whose radii the cutoff covers",
                 atom->tag[i], type[i], radius[i], maxrad[type[i]], type[i]);
}

/* ---------------------------------------------------------------------- */

double PairHertzCapillary::init_one(int i, int j)
{
  // mixing: geometric mean of all three coefficients
  if (setflag[i][j] == 0) {
    hardness[i][j] = std::sqrt(hardness[i][i] * hardness[j][j]);
    fcap[i][j] = std::sqrt(fcap[i][i] * fcap[j][j]);
    ecap[i][j] = std::sqrt(ecap[i][i] * ecap[j][j]);
  }

  scrit[i][j] = (fcap[i][j] > 0.0 && ecap[i][j] > 0.0) ? ecap[i][j] / fcap[i][j] : 0.0;

  // a bridge lives up to s_c beyond contact: the cutoff must cover it,
  // or a stretched bridge would drop out of the neighbor list
  cut[i][j] = maxrad[i] + maxrad[j] + scrit[i][j];

  hardness[j][i] = hardness[i][j];
  fcap[j][i] = fcap[i][j];
  ecap[j][i] = ecap[i][j];
  scrit[j][i] = scrit[i][j];
  cut[j][i] = cut[i][j];
  return cut[i][j];
}

/* ----------------------------------------------------------------------
   fix adapt changed coefficients or the exponent during a run: mix them
   again, and choose the pair loop again at the next force evaluation
------------------------------------------------------------------------- */

void PairHertzCapillary::reinit()
{
  // the values fix adapt sets get the checks of pair_style and pair_coeff
  if (!(exponent > 0.0))
    error->all(FLERR,
               "Pair style hertz/capillary: fix adapt set exponent n = {}, out of range; it "
               "must be > 0: change the values of the fix adapt variable",
               exponent);
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++)
      if (setflag[i][j])
        check_coefficients(hardness[i][j], fcap[i][j], ecap[i][j],
                           fmt::format("Pair style hertz/capillary: fix adapt set types {} {} to "
                                       "values out of range (change the fix adapt variable):",
                                       i, j));
  Pair::reinit();
  kernel_stale = true;
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::setup()
{
  check_box();
}

/* ----------------------------------------------------------------------
   an atom must never have two images of the same partner in its neighbor
   list, or bridges keyed by atom ID would be confused: periodic widths must
   exceed twice the neighbor cutoff (pair cutoff + skin); for a tilted box,
   at the largest tilt fix deform flips at
------------------------------------------------------------------------- */

void PairHertzCapillary::check_box()
{
  const double lx = domain->xprd, ly = domain->yprd, lz = domain->zprd;
  double wx = lx, wy = ly, wz = lz;
  if (domain->triclinic) {
    const double xy = std::max(std::fabs(domain->xy), 0.5 * lx);
    wx = lx * ly / std::sqrt(ly * ly + xy * xy);
    if (domain->dimension == 3) {
      const double xz = std::max(std::fabs(domain->xz), 0.5 * lx);
      const double yz = std::max(std::fabs(domain->yz), 0.5 * ly);
      wx = std::min(wx, lx * lz / std::sqrt(lz * lz + xz * xz));
      wy = ly * lz / std::sqrt(lz * lz + yz * yz);
    }
  }
  // the style's own largest cutoff (cutforce is not set for a sub-style of
  // pair_style hybrid)
  double cutmax = 0.0;
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) cutmax = std::max(cutmax, cut[i][j]);
  const double cutneigh = std::max(neighbor->cutneighmax, cutmax);
  const double need = 2.0 * cutneigh;
  const char *dims = "xyz";
  const double widths[3] = {wx, wy, wz};
  for (int d = 0; d < domain->dimension; d++) {
    if (domain->periodicity[d] && widths[d] <= need)
      error->all(FLERR,
                 "Pair style hertz/capillary: periodic box width {:.6g} along {} is below twice "
                 "the neighbor cutoff (pair cutoff {:.6g} + skin = {:.6g}); enlarge the box "
                 "to more than {:.6g} or reduce the skin",
                 widths[d], dims[d], cutmax, cutneigh, need);
  }
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::compute(int eflag, int vflag)
{
  ev_init(eflag, vflag);
  if (track_events) clear_events();
  store->events = track_events ? atomevent : nullptr;
  if (kernel_stale) choose_kernel();
  if (check_radius_every_step) check_radii();
  (this->*kernel[evflag ? 1 : 0])();
  if (eflag_global) tally_pvector();
}

/* ----------------------------------------------------------------------
   the pair loop of this run.  2D: distances in the xy plane, z neither
   read nor written; with all atoms in one z plane the same forces to the
   bit as the 3D loop, which only adds exact zeros.  One coefficient set
   for every type pair (pair_coeff * *, or equal values): the loop reads
   no atom types, with the same values.  Called at the first force
   evaluation after init, when init_one() has set the mixed coefficients
------------------------------------------------------------------------- */

void PairHertzCapillary::choose_kernel()
{
  const std::string refused = Wetgran::select_isa(isa);
  if (!refused.empty()) error->all(FLERR, "Pair style hertz/capillary: {}", refused);

  bool uniform = true;
  const int ntypes = atom->ntypes;
  for (int i = 1; i <= ntypes && uniform; i++)
    for (int j = 1; j <= ntypes; j++)
      if (hardness[i][j] != hardness[1][1] || fcap[i][j] != fcap[1][1] ||
          scrit[i][j] != scrit[1][1]) {
        uniform = false;
        break;
      }

  if (domain->dimension == 2) {
    kernel[0] = uniform ? pick<0, 2, 1>() : pick<0, 2, 0>();
    kernel[1] = uniform ? pick<1, 2, 1>() : pick<1, 2, 0>();
  } else {
    kernel[0] = uniform ? pick<0, 3, 1>() : pick<0, 3, 0>();
    kernel[1] = uniform ? pick<1, 3, 1>() : pick<1, 3, 0>();
  }
  kernel_stale = false;

  const std::string note =
      fmt::format("Pair style hertz/capillary: pair loop for exponent {}, {}d, {}, {} copy\n",
                  exponent, domain->dimension,
                  uniform ? "one coefficient set" : "coefficients per type pair",
                  Wetgran::isa_name(isa));
  if (note != kernel_note) {
    kernel_note = note;
    if (comm->me == 0) utils::logmesg(lmp, note);
  }
}

template <int EVFLAG, int DIM, int UNI>
PairHertzCapillary::Kernel PairHertzCapillary::pick() const
{
  switch (Wetgran::classify_exponent(exponent)) {
    case Exponent::HALF: return pick_isa<Exponent::HALF, EVFLAG, DIM, UNI>();
    case Exponent::ONE: return pick_isa<Exponent::ONE, EVFLAG, DIM, UNI>();
    case Exponent::THREEHALF: return pick_isa<Exponent::THREEHALF, EVFLAG, DIM, UNI>();
    default: return pick_isa<Exponent::GENERAL, EVFLAG, DIM, UNI>();
  }
}

template <Exponent E, int EVFLAG, int DIM, int UNI>
PairHertzCapillary::Kernel PairHertzCapillary::pick_isa() const
{
#if WETGRAN_HAVE_X86_64_V3
  if (isa == Wetgran::Isa::X86_64_V3) return &PairHertzCapillary::eval_x86_64_v3<E, EVFLAG, DIM, UNI>;
#endif
  return &PairHertzCapillary::eval<E, EVFLAG, DIM, UNI>;
}

// the two copies of the loop (kernel_isa.h): the same source and operations
template <Exponent E, int EVFLAG, int DIM, int UNI> void PairHertzCapillary::eval()
{
  eval_body<E, EVFLAG, DIM, UNI>();
}

template <Exponent E, int EVFLAG, int DIM, int UNI>
WETGRAN_TARGET_X86_64_V3 void PairHertzCapillary::eval_x86_64_v3()
{
  eval_body<E, EVFLAG, DIM, UNI>();
}

/* ----------------------------------------------------------------------
   per-atom event flags of this force evaluation, zero for the owned atoms;
   with newton off the list holds a pair with a ghost on both ranks, so every
   owner flags its own atom; with newton on the owner of a ghost flags it
   when the event arrives (apply_event)
------------------------------------------------------------------------- */

void PairHertzCapillary::clear_events()
{
  if (atom->nmax > maxevent) {
    maxevent = atom->nmax;
    memory->destroy(atomevent);
    memory->create(atomevent, maxevent, "pair:atomevent");
  }
  for (int i = 0; i < atom->nlocal; i++) atomevent[i] = 0;
}

/* ---------------------------------------------------------------------- */

template <Exponent E, int EVFLAG, int DIM, int UNI>
WETGRAN_ALWAYS_INLINE void PairHertzCapillary::eval_body()
{
  double **x = atom->x;
  double **f = atom->f;
  const double *radius = atom->radius;
  const tagint *tag = atom->tag;
  const int *type = atom->type;
  const int nlocal = atom->nlocal;
  const double n = exponent;
  const int newton = newton_list ? 1 : 0;
  const bool track = track_events;

  // the bridge store is keyed by atom ID; between neighbor-list builds the
  // state is cached as one flag per list slot
  if (neighbor->ncalls != store->flags_build) map_bridges_to_list();

  std::vector<BridgeRecord> &records = store->records;
  char *const flagbase = store->flags.data();
  const bigint *const slot = store->slot.data();
  std::size_t maxpartners = 0;
  if (EVFLAG) maxoverlap = 0.0;

  const int inum = list->inum;
  const int *ilist = list->ilist;
  const int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;
  const double hard_u = hardness[1][1], fcap_u = fcap[1][1], scrit_u = scrit[1][1];

  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    const double xtmp = x[i][0], ytmp = x[i][1], ztmp = x[i][2];
    const double radi = radius[i];
    const int itype = UNI ? 1 : type[i];
    const double *const hard_i = hardness[itype];
    const double *const fcap_i = fcap[itype];
    const double *const scrit_i = scrit[itype];
    const int *jlist = firstneigh[i];
    const int jnum = numneigh[i];
    char *flag = flagbase + slot[i];

    for (int jj = 0; jj < jnum; jj++) {
      const int j = jlist[jj] & NEIGHMASK;
      const double delx = xtmp - x[j][0];
      const double dely = ytmp - x[j][1];
      const double delz = (DIM == 3) ? ztmp - x[j][2] : 0.0;
      const double rsq = (DIM == 3) ? delx * delx + dely * dely + delz * delz
                                    : delx * delx + dely * dely;
      const double radj = radius[j];
      const double radsum = radi + radj;

      // bridge state before this evaluation
      bool bridged = flag[jj];
      // no bridge and no contact (s > 0): no force, and no bridge can form
      if (!bridged && rsq > radsum * radsum) continue;

      // UNI: the one coefficient set, no type lookup
      const int jtype = UNI ? 1 : type[j];
      const double fc = UNI ? fcap_u : fcap_i[jtype];
      const double sc = UNI ? scrit_u : scrit_i[jtype];
      const bool jlocal = j < nlocal;
      const double r = std::sqrt(rsq);
      const double s = r - radsum;

      // hysteretic bridge update, before forces; with newton on, the owner
      // of a ghost j learns of the event in send_ghost_events()
      const BridgeEvent event = Wetgran::bridge_update(bridged, s, sc);
      if (event != BridgeEvent::NONE) {
        if (track) {
          atomevent[i] = 1;
          if (jlocal) atomevent[j] = 1;
        }
        if (event == BridgeEvent::FORMED) {
          flag[jj] = 1;
          FixBridgeStore::add_bridge(records[i], tag[j], 0.5, maxpartners);
          if (jlocal)
            FixBridgeStore::add_bridge(records[j], tag[i], 0.5, maxpartners);
          else if (newton)
            store->add_ghost_event(j, tag[i], 1, 0.0);
        } else {
          flag[jj] = 0;
          const double ediss = 0.5 * Wetgran::bridge_energy(fc, s);
          FixBridgeStore::remove_bridge(records[i], tag[j], ediss);
          if (jlocal)
            FixBridgeStore::remove_bridge(records[j], tag[i], ediss);
          else if (newton)
            store->add_ghost_event(j, tag[i], 0, ediss);
        }
      }

      // forces: Eq. (3a) repulsion on overlap, constant bridge attraction.
      // Without branches on the overlap or the bridge (both change from
      // pair to pair and would be mispredicted): the Hertz law of a zero
      // overlap is zero.  The same floating-point operations as the
      // branched form, so that newton-off runs are unchanged to the bit
      const double delta = Wetgran::positive_part(-s);
      const double frep = Wetgran::repulsion_force<E>(
          UNI ? hard_u : hard_i[jtype], Wetgran::reduced_radius(radi, radj), delta, n);
      const double fscalar = frep + (bridged ? Wetgran::bridge_force(fc) : 0.0);
      double evdwl = 0.0;
      if (EVFLAG) {
        if (delta > 0.0) {
          evdwl += Wetgran::repulsion_energy(frep, delta, n);
          // overlap in units of s_c (of length when s_c = 0), for run guards
          maxoverlap = std::max(maxoverlap, (sc > 0.0) ? delta / sc : delta);
        }
        if (bridged) evdwl += Wetgran::bridge_energy(fc, s);
      }
      if (fscalar == 0.0 && evdwl == 0.0) continue;

      // the force on a ghost j is kept with newton on (reverse comm)
      const double fpair = (r > 0.0) ? fscalar / r : 0.0;
      f[i][0] += delx * fpair;
      f[i][1] += dely * fpair;
      if (DIM == 3) f[i][2] += delz * fpair;
      if (newton || jlocal) {
        f[j][0] -= delx * fpair;
        f[j][1] -= dely * fpair;
        if (DIM == 3) f[j][2] -= delz * fpair;
      }
      if (EVFLAG) ev_tally(i, j, nlocal, newton, evdwl, 0.0, fpair, delx, dely, delz);
    }
  }
  if (newton_list) store->send_ghost_events();
  maxpartners = std::max(maxpartners, store->event_maxpartners);
  store->event_maxpartners = 0;
  if (maxpartners) store->ensure_maxexchange((int) maxpartners);
}

/* ----------------------------------------------------------------------
   after a neighbor-list build: the radii are still covered by the cutoff,
   and the store maps the bridges onto the new list (collective)
------------------------------------------------------------------------- */

void PairHertzCapillary::map_bridges_to_list()
{
  check_radii();
  store->map_to_list(list, newton_list, fcap, scrit);
}

/* ----------------------------------------------------------------------
   per-rank contributions; compute pair sums them over ranks.  The largest
   overlap is a maximum, not a sum: reduce it here and store it on rank 0
   only (zero elsewhere), so that the sum of compute pair is the maximum.
------------------------------------------------------------------------- */

void PairHertzCapillary::tally_pvector()
{
  // the counters of atoms deleted on this rank, then those of the owned atoms
  double nb = 0.0, nr = store->departed.ruptured, nf = store->departed.formed,
         ed = store->departed.dissipated;
  const std::vector<BridgeRecord> &records = store->records;
  for (int i = 0; i < atom->nlocal; i++) {
    nb += 0.5 * records[i].partners.size();
    nr += records[i].ruptured;
    nf += records[i].formed;
    ed += records[i].dissipated;
  }
  pvector[NBRIDGES] = nb;
  pvector[NRUPTURED] = nr;
  pvector[NFORMED] = nf;
  pvector[EDISSIPATED] = ed;

  double maxall = 0.0;
  MPI_Allreduce(&maxoverlap, &maxall, 1, MPI_DOUBLE, MPI_MAX, world);
  pvector[MAXOVERLAP] = (comm->me == 0) ? maxall : 0.0;
}

/* ----------------------------------------------------------------------
   pair energy and force with the bridge state as stored now
------------------------------------------------------------------------- */

double PairHertzCapillary::single(int i, int j, int itype, int jtype, double rsq,
                                  double /*factor_coul*/, double /*factor_lj*/, double &fforce)
{
  const double *radius = atom->radius;
  const tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;

  bool bridged = false;
  if (store) {
    const auto &recs = store->records;
    if (i < nlocal) {
      const auto &p = recs[i].partners;
      bridged = std::find(p.begin(), p.end(), tag[j]) != p.end();
    } else if (j < nlocal) {
      const auto &p = recs[j].partners;
      bridged = std::find(p.begin(), p.end(), tag[i]) != p.end();
    }
  }

  const double r = std::sqrt(rsq);
  const double s = r - (radius[i] + radius[j]);
  double fscalar = 0.0, eng = 0.0;
  if (s < 0.0) {
    const double delta = -s;
    const double frep = Wetgran::repulsion_force<Exponent::GENERAL>(
        hardness[itype][jtype], Wetgran::reduced_radius(radius[i], radius[j]), delta, exponent);
    fscalar += frep;
    eng += Wetgran::repulsion_energy(frep, delta, exponent);
  }
  if (bridged) {
    fscalar += Wetgran::bridge_force(fcap[itype][jtype]);
    eng += Wetgran::bridge_energy(fcap[itype][jtype], s);
  }
  fforce = (r > 0.0) ? fscalar / r : 0.0;
  return eng;
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::write_restart(FILE *fp)
{
  write_restart_settings(fp);
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      fwrite(&setflag[i][j], sizeof(int), 1, fp);
      if (setflag[i][j]) {
        fwrite(&hardness[i][j], sizeof(double), 1, fp);
        fwrite(&fcap[i][j], sizeof(double), 1, fp);
        fwrite(&ecap[i][j], sizeof(double), 1, fp);
      }
    }
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::read_restart(FILE *fp)
{
  read_restart_settings(fp);
  allocate();
  const int me = comm->me;
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++) {
      if (me == 0) utils::sfread(FLERR, &setflag[i][j], sizeof(int), 1, fp, nullptr, error);
      MPI_Bcast(&setflag[i][j], 1, MPI_INT, 0, world);
      if (setflag[i][j]) {
        if (me == 0) {
          utils::sfread(FLERR, &hardness[i][j], sizeof(double), 1, fp, nullptr, error);
          utils::sfread(FLERR, &fcap[i][j], sizeof(double), 1, fp, nullptr, error);
          utils::sfread(FLERR, &ecap[i][j], sizeof(double), 1, fp, nullptr, error);
        }
        MPI_Bcast(&hardness[i][j], 1, MPI_DOUBLE, 0, world);
        MPI_Bcast(&fcap[i][j], 1, MPI_DOUBLE, 0, world);
        MPI_Bcast(&ecap[i][j], 1, MPI_DOUBLE, 0, world);
      }
    }
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::write_restart_settings(FILE *fp)
{
  fwrite(&exponent, sizeof(double), 1, fp);
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::read_restart_settings(FILE *fp)
{
  if (comm->me == 0) utils::sfread(FLERR, &exponent, sizeof(double), 1, fp, nullptr, error);
  MPI_Bcast(&exponent, 1, MPI_DOUBLE, 0, world);
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::write_data(FILE *fp)
{
  for (int i = 1; i <= atom->ntypes; i++)
    fmt::print(fp, "{} {:.17g} {:.17g} {:.17g}\n", i, hardness[i][i], fcap[i][i], ecap[i][i]);
}

/* ---------------------------------------------------------------------- */

void PairHertzCapillary::write_data_all(FILE *fp)
{
  for (int i = 1; i <= atom->ntypes; i++)
    for (int j = i; j <= atom->ntypes; j++)
      fmt::print(fp, "{} {} {:.17g} {:.17g} {:.17g}\n", i, j, hardness[i][j], fcap[i][j],
                 ecap[i][j]);
}

/* ---------------------------------------------------------------------- */

void *PairHertzCapillary::extract(const char *str, int &dim)
{
  dim = 2;
  if (strcmp(str, "C") == 0) return (void *) hardness;
  if (strcmp(str, "Fc") == 0) return (void *) fcap;
  if (strcmp(str, "eps") == 0) return (void *) ecap;
  if (strcmp(str, "sc") == 0) return (void *) scrit;
  dim = 0;
  if (strcmp(str, "exponent") == 0) return (void *) &exponent;
  dim = 1;
  if (strcmp(str, "bridge_event") == 0) {
    // per-atom flags of the last force evaluation; the pointer may change
    // when atoms are added, so callers extract it again at every use
    track_events = true;
    if (!atomevent) clear_events();
    return (void *) atomevent;
  }
  return nullptr;
}

/* ---------------------------------------------------------------------- */

double PairHertzCapillary::memory_usage()
{
  double bytes = Pair::memory_usage();
  bytes += (double) maxevent * sizeof(int);
  return bytes;
}
