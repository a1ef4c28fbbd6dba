/* ----------------------------------------------------------------------
   wetgran - fix nve/gear: fifth-order Gear predictor-corrector (NVE)
------------------------------------------------------------------------- */

#include "fix_nve_gear.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "force.h"
#include "group.h"
#include "memory.h"
#include "modify.h"
#include "pair.h"
#include "update.h"

#include "gear_corrector.h"

#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;
using Wetgran::GEAR_ORDER;

/* ---------------------------------------------------------------------- */

FixNVEGear::FixNVEGear(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), hist(nullptr), dt_hist(0.0), unstarted(true), reset_at_events(false),
    planar(false), capillary(nullptr), isa(Wetgran::Isa::BASELINE),
    isa_noted(false)
{
  int iarg = 3;
  while (iarg < narg) {
    if (strcmp(arg[iarg], "reset_at_events") == 0) {
      if (iarg + 2 > narg)
        error->all(FLERR,
                   "Fix nve/gear: keyword 'reset_at_events' needs a value, yes or no "
                   "(default no): e.g. 'fix ID group nve/gear reset_at_events yes'");
      reset_at_events = utils::logical(FLERR, arg[iarg + 1], false, lmp) == 1;
      iarg += 2;
    } else
      error->all(FLERR,
                 "Fix nve/gear: unknown argument '{}'; usage: 'fix ID group nve/gear "
                 "[reset_at_events yes|no]'",
                 arg[iarg]);
  }

  time_integrate = 1;
  restart_global = 1;
  restart_peratom = 1;
  create_attribute = 1;
  maxexchange = NCOL;

  // the stored derivatives, readable as f_ID[1..12] (r_2x r_2y r_2z r_3x ... r_5z),
  // and f_ID[13] = 1 once the atom's r_2 was set from a force
  peratom_flag = 1;
  size_peratom_cols = NCOL;
  peratom_freq = 1;

  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);
  for (int i = 0; i < atom->nmax; i++) set_arrays(i);
}

/* ---------------------------------------------------------------------- */

FixNVEGear::~FixNVEGear()
{
  if (copymode) return;
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
  memory->destroy(hist);
}

/* ---------------------------------------------------------------------- */

int FixNVEGear::setmask()
{
  int mask = 0;
  mask |= INITIAL_INTEGRATE;
  mask |= FINAL_INTEGRATE;
  return mask;
}

/* ---------------------------------------------------------------------- */

void FixNVEGear::init()
{
  if (utils::strmatch(update->integrate_style, "^respa"))
    error->all(FLERR,
               "Fix {} ({}) does not support run_style {}: the Gear predictor-corrector "
               "needs exactly one force evaluation per step; use 'run_style verlet' or "
               "'fix {} {} nve' with rRESPA",
               id, style, update->integrate_style, id, group->names[igroup]);
  check_integrators();
  planar = enforced_planar();
  const Wetgran::Isa before = isa;
  const std::string refused = Wetgran::select_isa(isa);
  if (!refused.empty()) error->all(FLERR, "Fix {} ({}): {}", id, style, refused);
  if ((isa != before || !isa_noted) && comm->me == 0)
    utils::logmesg(lmp, "Fix {} ({}): {} copy of the predictor-corrector loops\n", id, style,
                   Wetgran::isa_name(isa));
  isa_noted = true;

  // the bridge events come from pair hertz/capillary; extract() switches its
  // per-atom event flags on
  capillary = nullptr;
  if (reset_at_events) {
    capillary = force->pair_match("hertz/capillary", 1);
    int dim = 0;
    if (!capillary || !capillary->extract("bridge_event", dim) || dim != 1)
      error->all(FLERR,
                 "Fix {} ({}) reset_at_events yes needs pair_style hertz/capillary (the "
                 "source of the bridge events), got pair style {}: use that pair style or "
                 "'reset_at_events no'",
                 id, style, force->pair_style ? force->pair_style : "none");
  }
}

/* ----------------------------------------------------------------------
   no atom of the group may be integrated by a second fix
------------------------------------------------------------------------- */

void FixNVEGear::check_integrators()
{
  const int *mask = atom->mask;
  const int nlocal = atom->nlocal;
  for (const auto &other : modify->get_fix_list()) {
    if (other == this || !other->time_integrate) continue;
    bigint mine = 0;
    for (int i = 0; i < nlocal; i++)
      if ((mask[i] & groupbit) && (mask[i] & other->groupbit)) mine++;
    bigint both = 0;
    MPI_Allreduce(&mine, &both, 1, MPI_LMP_BIGINT, MPI_SUM, world);
    if (both > 0)
      error->all(FLERR,
                 "Fix {} ({}): {} atom(s) of group {} are also integrated by fix {} ({}, "
                 "group {}); every atom needs exactly one time-integration fix: 'unfix {}' "
                 "or use disjoint groups",
                 id, style, both, group->names[igroup], other->id, other->style,
                 group->names[other->igroup], other->id);
  }
}

/* ----------------------------------------------------------------------
   2D with a fix enforce2d on every atom of the group and no post_force fix
   after it: f_z and v_z are zero before the corrector of every step, so z
   is not integrated at all (the same x, y to the bit as integrating the
   zeros, a third less work); otherwise z is integrated as fix nve does
------------------------------------------------------------------------- */

bool FixNVEGear::enforced_planar() const
{
  if (domain->dimension != 2) return false;
  const int *mask = atom->mask;
  const int nlocal = atom->nlocal;
  const auto &fixes = modify->get_fix_list();
  const int nfix = (int) fixes.size();
  for (int m = 0; m < nfix; m++) {
    if (!utils::strmatch(fixes[m]->style, "^enforce2d")) continue;
    bool last = true;
    for (int later = m + 1; later < nfix; later++)
      if (modify->fmask[later] & POST_FORCE) last = false;
    bigint outside = 0;
    for (int i = 0; i < nlocal; i++)
      if ((mask[i] & groupbit) && !(mask[i] & fixes[m]->groupbit)) outside++;
    bigint all = 0;
    MPI_Allreduce(&outside, &all, 1, MPI_LMP_BIGINT, MPI_SUM, world);
    if (last && all == 0) return true;
  }
  return false;
}

/* ----------------------------------------------------------------------
   dt^2 / (2 m) * ftm2v: the factor turning the force f into r_2;
   half_dt2 = dt^2 / 2 * ftm2v
------------------------------------------------------------------------- */

double FixNVEGear::half_dt2_over_m(int i, double half_dt2) const
{
  return half_dt2 / (atom->rmass ? atom->rmass[i] : atom->mass[atom->type[i]]);
}

/* ----------------------------------------------------------------------
   atoms without history: r_2 = dt^2/2 f/m from the current forces,
   r_3 = r_4 = r_5 = 0
------------------------------------------------------------------------- */

void FixNVEGear::start_atoms()
{
  if (!unstarted) return;
  unstarted = false;
  const double *const *f = atom->f;
  const int *mask = atom->mask;
  int nlocal = atom->nlocal;
  if (igroup == atom->firstgroup) nlocal = atom->nfirst;

  const double half_dt2 = 0.5 * update->dt * update->dt * force->ftm2v;
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit) || hist[i][VALID] != 0.0) continue;
    const double s = half_dt2_over_m(i, half_dt2);
    for (int d = 0; d < 3; d++) hist[i][d] = s * f[i][d];
    for (int k = 3; k < NDERIV; k++) hist[i][k] = 0.0;
    hist[i][VALID] = 1.0;
  }
}

/* ---------------------------------------------------------------------- */

void FixNVEGear::setup(int /*vflag*/)
{
  // derivatives kept from an earlier run or a restart file continue;
  // a new time step rescales them (also one set before the first run
  // after read_restart, which does not call reset_dt())
  if (dt_hist > 0.0 && dt_hist != update->dt) rescale(update->dt / dt_hist);
  dt_hist = update->dt;
  unstarted = true;    // full scan: group membership may have changed between runs
  start_atoms();

  // planar: z is not integrated; its stored derivatives are set to zero,
  // so that a later run without enforce2d does not start from stale ones
  if (planar) {
    const int *mask = atom->mask;
    for (int i = 0; i < atom->nlocal; i++)
      if (mask[i] & groupbit)
        for (int k = 2; k < NDERIV; k += 3) hist[i][k] = 0.0;
  }
}

/* ----------------------------------------------------------------------
   predictor: Taylor series of r_0..r_5, then forces at the predicted r_0
------------------------------------------------------------------------- */

void FixNVEGear::initial_integrate(int /*vflag*/)
{
  start_atoms();    // atoms created during the run
  const bool v3 = isa == Wetgran::Isa::X86_64_V3;
  if (planar) v3 ? predict_x86_64_v3<2>() : predict<2>();
  else v3 ? predict_x86_64_v3<3>() : predict<3>();
}

template <int NDIM> WETGRAN_ALWAYS_INLINE void FixNVEGear::predict_body()
{
  double **x = atom->x;
  double **v = atom->v;
  const int *mask = atom->mask;
  int nlocal = atom->nlocal;
  if (igroup == atom->firstgroup) nlocal = atom->nfirst;
  const double dt = update->dt;
  const double dtinv = 1.0 / dt;

  double r[GEAR_ORDER];
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    double *h = hist[i];
    for (int d = 0; d < NDIM; d++) {
      r[0] = x[i][d];
      r[1] = v[i][d] * dt;
      for (int k = 2; k < GEAR_ORDER; k++) r[k] = h[3 * (k - 2) + d];
      Wetgran::gear_predict(r);
      x[i][d] = r[0];
      v[i][d] = r[1] * dtinv;
      for (int k = 2; k < GEAR_ORDER; k++) h[3 * (k - 2) + d] = r[k];
    }
  }
}

/* ----------------------------------------------------------------------
   corrector with the forces at the predicted positions
------------------------------------------------------------------------- */

void FixNVEGear::final_integrate()
{
  // atoms whose bridge formed or ruptured in this force evaluation
  const int *events = nullptr;
  if (reset_at_events) {
    int dim = 0;
    events = static_cast<const int *>(capillary->extract("bridge_event", dim));
  }
  const bool v3 = isa == Wetgran::Isa::X86_64_V3;
  if (planar) v3 ? correct_x86_64_v3<2>(events) : correct<2>(events);
  else v3 ? correct_x86_64_v3<3>(events) : correct<3>(events);
}

template <int NDIM> WETGRAN_ALWAYS_INLINE void FixNVEGear::correct_body(const int *events)
{
  double **x = atom->x;
  double **v = atom->v;
  const double *const *f = atom->f;
  const int *mask = atom->mask;
  int nlocal = atom->nlocal;
  if (igroup == atom->firstgroup) nlocal = atom->nfirst;
  const double dt = update->dt;
  const double dtinv = 1.0 / dt;
  const double half_dt2 = 0.5 * dt * dt * force->ftm2v;

  double r[GEAR_ORDER];
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    double *h = hist[i];
    const double s = half_dt2_over_m(i, half_dt2);
    for (int d = 0; d < NDIM; d++) {
      r[0] = x[i][d];
      r[1] = v[i][d] * dt;
      for (int k = 2; k < GEAR_ORDER; k++) r[k] = h[3 * (k - 2) + d];
      Wetgran::gear_correct(r, Wetgran::gear_mismatch(s * f[i][d], r));
      x[i][d] = r[0];
      v[i][d] = r[1] * dtinv;
      for (int k = 2; k < GEAR_ORDER; k++) h[3 * (k - 2) + d] = r[k];
    }
    // at a force jump the old r_3..r_5 belong to the old force law: restart
    // them as at start-up (r_2 = dt^2/2 f/m already, since c_2 = 1)
    if (events && events[i])
      for (int k = 3; k < NDERIV; k++) h[k] = 0.0;
  }
}

// the two copies of each loop (kernel_isa.h): the same source and operations
template <int NDIM> void FixNVEGear::predict()
{
  predict_body<NDIM>();
}

template <int NDIM> WETGRAN_TARGET_X86_64_V3 void FixNVEGear::predict_x86_64_v3()
{
  predict_body<NDIM>();
}

template <int NDIM> void FixNVEGear::correct(const int *events)
{
  correct_body<NDIM>(events);
}

template <int NDIM> WETGRAN_TARGET_X86_64_V3 void FixNVEGear::correct_x86_64_v3(const int *events)
{
  correct_body<NDIM>(events);
}

/* ----------------------------------------------------------------------
   timestep command between runs, fix dt/reset: rescale r_2..r_5
------------------------------------------------------------------------- */

void FixNVEGear::reset_dt()
{
  if (dt_hist > 0.0 && dt_hist != update->dt) rescale(update->dt / dt_hist);
  if (dt_hist > 0.0) dt_hist = update->dt;
}

/* ---------------------------------------------------------------------- */

void FixNVEGear::rescale(double q)
{
  const int nlocal = atom->nlocal;
  double r[GEAR_ORDER];
  for (int i = 0; i < nlocal; i++) {
    for (int d = 0; d < 3; d++) {
      r[0] = r[1] = 0.0;    // r_1 = v dt rescales by itself
      for (int k = 2; k < GEAR_ORDER; k++) r[k] = hist[i][3 * (k - 2) + d];
      Wetgran::gear_rescale(r, q);
      for (int k = 2; k < GEAR_ORDER; k++) hist[i][3 * (k - 2) + d] = r[k];
    }
  }
}

/* ----------------------------------------------------------------------
   global restart state: the time step the derivatives are scaled with
------------------------------------------------------------------------- */

void FixNVEGear::write_restart(FILE *fp)
{
  double list[1] = {dt_hist};
  if (comm->me == 0) {
    int size = sizeof(list);
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(list, sizeof(double), 1, fp);
  }
}

/* ---------------------------------------------------------------------- */

void FixNVEGear::restart(char *buf)
{
  double list[1];
  std::memcpy(list, buf, sizeof(list));
  dt_hist = list[0];
}

/* ---------------------------------------------------------------------- */

void FixNVEGear::grow_arrays(int nmax)
{
  memory->grow(hist, nmax, NCOL, "nve/gear:hist");
  array_atom = hist;
}

/* ---------------------------------------------------------------------- */

void FixNVEGear::copy_arrays(int i, int j, int /*delflag*/)
{
  for (int k = 0; k < NCOL; k++) hist[j][k] = hist[i][k];
}

/* ---------------------------------------------------------------------- */

void FixNVEGear::set_arrays(int i)
{
  for (int k = 0; k < NCOL; k++) hist[i][k] = 0.0;
  unstarted = true;
}

/* ---------------------------------------------------------------------- */

int FixNVEGear::pack_exchange(int i, double *buf)
{
  for (int k = 0; k < NCOL; k++) buf[k] = hist[i][k];
  return NCOL;
}

/* ---------------------------------------------------------------------- */

int FixNVEGear::unpack_exchange(int nlocal, double *buf)
{
  for (int k = 0; k < NCOL; k++) hist[nlocal][k] = buf[k];
  if (hist[nlocal][VALID] == 0.0) unstarted = true;
  return NCOL;
}

/* ----------------------------------------------------------------------
   restart chunk: size, then the NCOL values
------------------------------------------------------------------------- */

int FixNVEGear::pack_restart(int i, double *buf)
{
  buf[0] = NCOL + 1;
  for (int k = 0; k < NCOL; k++) buf[k + 1] = hist[i][k];
  return NCOL + 1;
}

/* ---------------------------------------------------------------------- */

void FixNVEGear::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;

  // skip to the nth chunk; each chunk starts with its own size

  int m = 0;
  for (int k = 0; k < nth; k++) m += static_cast<int>(extra[nlocal][m]);
  m++;
  for (int k = 0; k < NCOL; k++) hist[nlocal][k] = extra[nlocal][m++];
  if (hist[nlocal][VALID] == 0.0) unstarted = true;
}

/* ---------------------------------------------------------------------- */

int FixNVEGear::size_restart(int /*i*/)
{
  return NCOL + 1;
}

/* ---------------------------------------------------------------------- */

int FixNVEGear::maxsize_restart()
{
  return NCOL + 1;
}

/* ---------------------------------------------------------------------- */

double FixNVEGear::memory_usage()
{
  return (double) atom->nmax * NCOL * sizeof(double);
}
