/* ----------------------------------------------------------------------
   wetgran - per-atom store of capillary bridges
------------------------------------------------------------------------- */

#include "fix_bridge_store.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "hertz_capillary_law.h"
#include "neigh_list.h"
#include "neighbor.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <unordered_map>
#include <unordered_set>

using namespace LAMMPS_NS;
using namespace FixConst;

// newton on: most bridge events of one ghost atom in one step (a ghost
// can form a bridge with every owned atom it touches); sizes reverse comm
static constexpr int MAXGHOSTEVENTS = 24;

/* ---------------------------------------------------------------------- */

FixBridgeStore::FixBridgeStore(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
{
  if (narg != 3)
    error->all(FLERR, "Fix {} is internal to pair style hertz/capillary: do not define it", STYLE);

  restart_global = 1;
  restart_peratom = 1;
  create_attribute = 1;
  maxexchange_dynamic = 1;
  maxexchange = NHEADER + 1;
  comm_reverse = 1 + 3 * MAXGHOSTEVENTS;

  grow_arrays(atom->nmax);
  atom->add_callback(Atom::GROW);
  atom->add_callback(Atom::RESTART);
}

/* ---------------------------------------------------------------------- */

FixBridgeStore::~FixBridgeStore()
{
  atom->delete_callback(id, Atom::GROW);
  atom->delete_callback(id, Atom::RESTART);
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::setmask()
{
  return 0;
}

/* ---------------------------------------------------------------------- */

void FixBridgeStore::grow_arrays(int nmax)
{
  if ((int) records.size() < nmax) records.resize(nmax);
}

/* ---------------------------------------------------------------------- */

void FixBridgeStore::copy_arrays(int i, int j, int delflag)
{
  if (delflag) {
    // atom j leaves this rank: migrated (packed for exchange just before)
    // or deleted; a deleted atom's counters stay, and each of its open
    // bridges counts as ruptured by its half (the partner books the other
    // half in follow_ids() or at the next list build), without dissipation
    BridgeRecord &gone = records[j];
    if (!gone.exported) {
      departed.formed += gone.formed;
      departed.ruptured += gone.ruptured + 0.5 * (double) gone.partners.size();
      departed.dissipated += gone.dissipated;
    }
    if (i != j)
      records[j] = std::move(records[i]);
    else
      records[j] = BridgeRecord();
  } else
    records[j] = records[i];
}

/* ---------------------------------------------------------------------- */

void FixBridgeStore::set_arrays(int i)
{
  records[i] = BridgeRecord();
}

/* ---------------------------------------------------------------------- */

void FixBridgeStore::ensure_maxexchange(int maxpartners)
{
  maxexchange = std::max(maxexchange, NHEADER + 1 + maxpartners);
}

/* ----------------------------------------------------------------------
   record layout: size, formed, ruptured, dissipated, count, IDs..., own ID
   (restart files of earlier versions end after the IDs: the own ID is then
   the atom's ID as read)
------------------------------------------------------------------------- */

int FixBridgeStore::pack_record(int i, double *buf) const
{
  const BridgeRecord &rec = records[i];
  const int count = (int) rec.partners.size();
  const int n = NHEADER + count + 1;
  buf[0] = n;
  buf[1] = rec.formed;
  buf[2] = rec.ruptured;
  buf[3] = rec.dissipated;
  buf[4] = count;
  for (int k = 0; k < count; ++k) buf[NHEADER + k] = ubuf(rec.partners[k]).d;
  buf[NHEADER + count] = ubuf(rec.self).d;
  return n;
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::unpack_record(int i, const double *buf)
{
  BridgeRecord &rec = records[i];
  const int n = (int) buf[0];
  rec.formed = buf[1];
  rec.ruptured = buf[2];
  rec.dissipated = buf[3];
  const int count = (int) buf[4];
  rec.partners.resize(count);
  for (int k = 0; k < count; ++k) rec.partners[k] = (tagint) ubuf(buf[NHEADER + k]).i;
  rec.self = (n > NHEADER + count) ? (tagint) ubuf(buf[NHEADER + count]).i : atom->tag[i];
  rec.exported = false;
  maxexchange = std::max(maxexchange, NHEADER + 1 + count);
  return n;
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::pack_exchange(int i, double *buf)
{
  records[i].exported = true;    // leaves this rank: not a deletion (copy_arrays)
  return pack_record(i, buf);
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::unpack_exchange(int nlocal, double *buf)
{
  grow_arrays(nlocal + 1);
  return unpack_record(nlocal, buf);
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::pack_restart(int i, double *buf)
{
  return pack_record(i, buf);
}

/* ---------------------------------------------------------------------- */

void FixBridgeStore::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;

  // skip to the nth chunk; each chunk starts with its own size

  int m = 0;
  for (int k = 0; k < nth; k++) m += static_cast<int>(extra[nlocal][m]);
  unpack_record(nlocal, &extra[nlocal][m]);
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::size_restart(int i)
{
  return NHEADER + (int) records[i].partners.size() + 1;
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::maxsize_restart()
{
  std::size_t maxp = 0;
  for (int i = 0; i < atom->nlocal; i++) maxp = std::max(maxp, records[i].partners.size());
  return NHEADER + (int) maxp + 1;
}

/* ----------------------------------------------------------------------
   global restart: the counters of deleted atoms, summed over ranks
------------------------------------------------------------------------- */

void FixBridgeStore::write_restart(FILE *fp)
{
  const double mine[3] = {departed.formed, departed.ruptured, departed.dissipated};
  double sum[3];
  MPI_Allreduce(mine, sum, 3, MPI_DOUBLE, MPI_SUM, world);
  if (comm->me == 0) {
    const int size = sizeof(sum);
    fwrite(&size, sizeof(int), 1, fp);
    fwrite(sum, sizeof(double), 3, fp);
  }
}

/* ---------------------------------------------------------------------- */

void FixBridgeStore::restart(char *buf)
{
  double sum[3];
  std::memcpy(sum, buf, sizeof(sum));
  departed = BridgeCounters();
  if (comm->me == 0) {
    departed.formed = sum[0];
    departed.ruptured = sum[1];
    departed.dissipated = sum[2];
  }
}

/* ----------------------------------------------------------------------
   atom IDs that changed since the last call: (previous ID, ID) of every
   owned atom whose ID differs from its record's, gathered on all ranks.
   A partner whose previous ID was renamed gets the new ID; a partner ID
   that another atom took over (and was not renamed itself) belonged to a
   deleted atom.  Any other partner is unchanged.  New atoms (own ID 0)
   only take their ID.  One reduction when nothing changed; the gather is
   of the renamed atoms only, as after delete_atoms compress yes.
------------------------------------------------------------------------- */

bigint FixBridgeStore::follow_ids()
{
  const tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  std::vector<tagint> moved;    // previous ID, ID
  int state[2] = {0, 0};        // any ID changed, any bridge
  for (int i = 0; i < nlocal; i++) {
    const BridgeRecord &rec = records[i];
    if (rec.self != tag[i]) moved.insert(moved.end(), {rec.self, tag[i]});
    if (!rec.partners.empty()) state[1] = 1;
  }
  state[0] = moved.empty() ? 0 : 1;
  if (comm->nprocs > 1) {
    int all[2];
    MPI_Allreduce(state, all, 2, MPI_INT, MPI_MAX, world);
    state[0] = all[0];
    state[1] = all[1];
  }
  if (!state[0]) return 0;

  bigint lost = 0;
  if (state[1]) {
    std::vector<tagint> all = moved;
    if (comm->nprocs > 1) {
      const int nprocs = comm->nprocs;
      int nsend = (int) moved.size();
      std::vector<int> counts(nprocs), displs(nprocs, 0);
      MPI_Allgather(&nsend, 1, MPI_INT, counts.data(), 1, MPI_INT, world);
      for (int p = 1; p < nprocs; p++) displs[p] = displs[p - 1] + counts[p - 1];
      all.resize(displs[nprocs - 1] + counts[nprocs - 1]);
      MPI_Allgatherv(moved.data(), nsend, MPI_LMP_TAGINT, all.data(), counts.data(),
                     displs.data(), MPI_LMP_TAGINT, world);
    }
    std::unordered_map<tagint, tagint> renamed;
    std::unordered_set<tagint> taken;
    renamed.reserve(all.size() / 2);
    taken.reserve(all.size() / 2);
    for (std::size_t k = 0; k < all.size(); k += 2) {
      taken.insert(all[k + 1]);
      if (all[k] == 0) continue;
      if (!renamed.emplace(all[k], all[k + 1]).second)
        error->all(FLERR,
                   "Pair style hertz/capillary: atoms {} and {} both had ID {} when the "
                   "bridges were last updated, so the bridges cannot follow the new atom IDs; "
                   "renumber atoms only with delete_atoms or reset_atoms id, or redefine the "
                   "pair style (which forgets the bridges) after the command that copied them",
                   renamed[all[k]], all[k + 1], all[k]);
    }
    for (int i = 0; i < nlocal; i++) {
      BridgeRecord &rec = records[i];
      auto &p = rec.partners;
      for (std::size_t k = 0; k < p.size();) {
        const auto it = renamed.find(p[k]);
        if (it != renamed.end()) {
          p[k++] = it->second;
        } else if (taken.count(p[k])) {
          // the partner was deleted and its ID reused: its half was booked
          // when it was deleted, this is the other
          p[k] = p.back();
          p.pop_back();
          rec.ruptured += 0.5;
          lost++;
        } else
          k++;
      }
    }
  }
  for (int i = 0; i < nlocal; i++) records[i].self = tag[i];

  bigint lostall = lost;
  if (comm->nprocs > 1) MPI_Allreduce(&lost, &lostall, 1, MPI_LMP_BIGINT, MPI_SUM, world);
  return lostall;
}

/* ---------------------------------------------------------------------- */

double FixBridgeStore::memory_usage()
{
  double bytes = (double) records.capacity() * sizeof(BridgeRecord);
  bytes += (double) flags.capacity() * sizeof(char);
  bytes += (double) slot.capacity() * sizeof(bigint);
  bytes += (double) found.capacity() * sizeof(int);
  for (const auto &rec : records) bytes += (double) rec.partners.capacity() * sizeof(tagint);
  return bytes;
}

/* ----------------------------------------------------------------------
   after a neighbor-list build: one flag per list slot from the ID-keyed
   store.  A bridge whose pair is not in the new list
   has a partner beyond the neighbor cutoff, hence beyond s_c: it ruptured
   in this step.  With newton on, a pair with a ghost j is in one list only:
   the bridges found for ghosts are summed onto their owners (reverse comm).
   Collective: every rank builds its lists at the same step.
------------------------------------------------------------------------- */

void FixBridgeStore::map_to_list(NeighList *list, bool newton, double **fc, double **sc)
{
  newton_list = newton;
  fcap = fc;
  scrit = sc;

  // atom IDs renumbered since the last build (delete_atoms, reset_atoms id)
  bigint lost = follow_ids();

  const tagint *tag = atom->tag;
  const int nlocal = atom->nlocal;
  const int nall = nlocal + atom->nghost;
  const int inum = list->inum;
  const int *ilist = list->ilist;
  const int *numneigh = list->numneigh;
  int **firstneigh = list->firstneigh;

  slot.assign(atom->nmax, 0);
  found.assign(newton_list ? nall : nlocal, 0);
  bigint total = 0;
  for (int ii = 0; ii < inum; ii++) total += numneigh[ilist[ii]];
  flags.assign(total, 0);

  bigint pos = 0;
  for (int ii = 0; ii < inum; ii++) {
    const int i = ilist[ii];
    slot[i] = pos;
    const auto &p = records[i].partners;
    const int *jlist = firstneigh[i];
    const int jnum = numneigh[i];
    if (!p.empty()) {
      for (int jj = 0; jj < jnum; jj++) {
        const int j = jlist[jj] & NEIGHMASK;
        if (std::find(p.begin(), p.end(), tag[j]) == p.end()) continue;
        flags[pos + jj] = 1;
        found[i]++;
        if (j < nlocal || newton_list) found[j]++;
      }
    }
    pos += jnum;
  }
  if (newton_list) {
    comm_mode = COMM_FOUND;
    comm->reverse_comm(this, 1);
  }

  std::vector<double> unknown;
  for (int i = 0; i < nlocal; i++)
    if ((std::size_t) found[i] < records[i].partners.size()) resolve_unseen(i, unknown);
  lost += rupture_unknown(unknown);
  flags_build = neighbor->ncalls;

  if (lost > 0 && !lost_warned) {
    lost_warned = true;
    if (comm->me == 0)
      error->warning(FLERR,
                     "Pair style hertz/capillary: {} capillary bridge end(s) lost their partner "
                     "atom (deleted): booked as ruptures without dissipated energy",
                     lost);
  }
}

/* ----------------------------------------------------------------------
   newton on: bridge events of ghost atoms, kept per atom index until
   send_ghost_events() hands them to the owners
------------------------------------------------------------------------- */

void FixBridgeStore::add_ghost_event(int j, tagint partner, int formed, double ediss)
{
  if ((int) event_head.size() <= j) event_head.resize(atom->nmax, -1);
  if (event_head[j] < 0) event_touched.push_back(j);
  ghost_events.push_back({partner, ediss, formed, event_head[j]});
  event_head[j] = (int) ghost_events.size() - 1;
}

/* ----------------------------------------------------------------------
   an event of owned atom i with partner ID t, received from a ghost image
------------------------------------------------------------------------- */

void FixBridgeStore::apply_event(int i, tagint partner, int formed, double ediss)
{
  if (formed)
    add_bridge(records[i], partner, 0.5, event_maxpartners);
  else
    remove_bridge(records[i], partner, ediss);
  if (events) events[i] = 1;
}

/* ----------------------------------------------------------------------
   reverse comm of the ghost events of this step; on one rank only when
   there are any, on several when any rank has one (one reduction)
------------------------------------------------------------------------- */

void FixBridgeStore::send_ghost_events()
{
  int any = ghost_events.empty() ? 0 : 1;
  if (comm->nprocs > 1) {
    int anyall = 0;
    MPI_Allreduce(&any, &anyall, 1, MPI_INT, MPI_MAX, world);
    any = anyall;
  }
  if (!any) return;
  comm_mode = COMM_EVENTS;
  comm->reverse_comm(this);
  for (const int j : event_touched) event_head[j] = -1;
  event_touched.clear();
  ghost_events.clear();
}

/* ----------------------------------------------------------------------
   COMM_FOUND: bridges found per ghost; COMM_EVENTS: per ghost, the number
   of its events, then partner ID, formed, dissipated energy of each
------------------------------------------------------------------------- */

int FixBridgeStore::pack_reverse_comm(int n, int first, double *buf)
{
  int m = 0;
  const int last = first + n;
  if (comm_mode == COMM_FOUND) {
    for (int i = first; i < last; i++) buf[m++] = found[i];
    return m;
  }
  const int nhead = (int) event_head.size();
  for (int i = first; i < last; i++) {
    const int start = m++;
    int count = 0;
    for (int e = (i < nhead) ? event_head[i] : -1; e >= 0; e = ghost_events[e].next) {
      if (++count > MAXGHOSTEVENTS)
        error->one(FLERR,
                   "Pair style hertz/capillary: ghost atom {} has more than {} bridge events "
                   "in one step; use 'newton off'",
                   atom->tag[i], MAXGHOSTEVENTS);
      buf[m++] = ubuf(ghost_events[e].partner).d;
      buf[m++] = ghost_events[e].formed;
      buf[m++] = ghost_events[e].ediss;
    }
    buf[start] = count;
  }
  return m;
}

/* ---------------------------------------------------------------------- */

void FixBridgeStore::unpack_reverse_comm(int n, int *list, double *buf)
{
  int m = 0;
  const int nlocal = atom->nlocal;
  if (comm_mode == COMM_FOUND) {
    for (int i = 0; i < n; i++) found[list[i]] += (int) buf[m++];
    return;
  }
  for (int i = 0; i < n; i++) {
    const int j = list[i];
    const int count = (int) buf[m++];
    for (int c = 0; c < count; c++, m += 3) {
      const tagint partner = (tagint) ubuf(buf[m]).i;
      const int formed = (int) buf[m + 1];
      // j may be a ghost itself (a corner image): pass the event on
      if (j < nlocal)
        apply_event(j, partner, formed, buf[m + 2]);
      else
        add_ghost_event(j, partner, formed, buf[m + 2]);
    }
  }
}

/* ----------------------------------------------------------------------
   owned atom i holds a bridge whose pair is not in the neighbor list: the
   partner (at its closest image) is beyond the neighbor cutoff, hence
   beyond s_c, so the bridge ruptured in this step; atom i books its half
   (the partner's owner books the other).  A partner not known on this rank
   is farther than the ghost cutoff: appended to unknown as a query for
   rupture_unknown().
------------------------------------------------------------------------- */

void FixBridgeStore::resolve_unseen(int i, std::vector<double> &unknown)
{
  BridgeRecord &rec = records[i];
  double **x = atom->x;
  const std::vector<tagint> partners = rec.partners;
  rec.partners.clear();
  for (const tagint t : partners) {
    const int j = closest_partner(i, t);
    if (j < 0) {
      unknown.insert(unknown.end(), {(double) i, ubuf(atom->tag[i]).d, ubuf(t).d,
                                     (double) atom->type[i], x[i][0], x[i][1], x[i][2],
                                     atom->radius[i]});
      continue;
    }
    const double delx = x[i][0] - x[j][0];
    const double dely = x[i][1] - x[j][1];
    const double delz = x[i][2] - x[j][2];
    const double rsq = delx * delx + dely * dely + delz * delz;
    const int itype = atom->type[i], jtype = atom->type[j];
    if (rsq > neighbor->cutneighsq[itype][jtype]) {
      // not in the list, so beyond s_c: ruptured
      const double s = std::sqrt(rsq) - (atom->radius[i] + atom->radius[j]);
      rec.ruptured += 0.5;
      rec.dissipated += 0.5 * Wetgran::bridge_energy(fcap[itype][jtype], s);
    } else {
      rec.partners.push_back(t);    // in the list: the pair loop updates it
    }
  }
}

/* ----------------------------------------------------------------------
   bridges whose partner is unknown on the rank of the owned atom: the
   partner's owner returns the separation s of the minimum image, and the
   owned atom books its half of the rupture with Fc s (the bridge energy
   that disappears, as for a rupture in the pair loop).  Collective; one
   reduction per build when no partner is unknown, none on one rank.
   Returns the number of bridge ends whose partner exists nowhere.
------------------------------------------------------------------------- */

bigint FixBridgeStore::rupture_unknown(const std::vector<double> &unknown)
{
  // query: local index, ID, partner ID, type, x, y, z, radius
  constexpr int QSIZE = 8;
  int nsend = (int) unknown.size();
  std::vector<double> all;
  int first = 0;
  if (comm->nprocs == 1) {
    if (nsend == 0) return 0;
    all = unknown;
  } else {
    const int nprocs = comm->nprocs;
    std::vector<int> counts(nprocs), displs(nprocs, 0);
    MPI_Allgather(&nsend, 1, MPI_INT, counts.data(), 1, MPI_INT, world);
    for (int p = 1; p < nprocs; p++) displs[p] = displs[p - 1] + counts[p - 1];
    const int ntotal = displs[nprocs - 1] + counts[nprocs - 1];
    if (ntotal == 0) return 0;
    all.resize(ntotal);
    MPI_Allgatherv(unknown.data(), nsend, MPI_DOUBLE, all.data(), counts.data(),
                   displs.data(), MPI_DOUBLE, world);
    first = displs[comm->me];
  }

  // answers: s and the partner's type, from the rank that owns the partner
  const int nq = (int) all.size() / QSIZE;
  std::vector<double> mine(2 * nq, -1.0), answer(2 * nq, -1.0);
  double **x = atom->x;
  const int nlocal = atom->nlocal;
  for (int q = 0; q < nq; q++) {
    const double *qu = &all[QSIZE * q];
    const tagint t = (tagint) ubuf(qu[2]).i;
    int j = -1;
    if (atom->map_style != Atom::MAP_NONE) {
      j = mapped(t);
      if (j >= nlocal) j = -1;
    } else {
      for (int k = 0; k < nlocal && j < 0; k++)
        if (atom->tag[k] == t) j = k;
    }
    if (j < 0) continue;
    double del[3] = {qu[4] - x[j][0], qu[5] - x[j][1], qu[6] - x[j][2]};
    domain->minimum_image(FLERR, del[0], del[1], del[2]);
    const double r = std::sqrt(del[0] * del[0] + del[1] * del[1] + del[2] * del[2]);
    mine[2 * q] = r - (qu[7] + atom->radius[j]);
    mine[2 * q + 1] = atom->type[j];
  }
  if (comm->nprocs == 1)
    answer = mine;
  else
    MPI_Allreduce(mine.data(), answer.data(), 2 * nq, MPI_DOUBLE, MPI_MAX, world);

  // a partner unknown within s_c cannot be: the ghost cutoff exceeds the pair cutoff
  for (int q = 0; q < nq; q++) {
    const double *qu = &all[QSIZE * q];
    const int jtype = (int) answer[2 * q + 1];
    if (jtype < 1) continue;
    const double sc = scrit[(int) qu[3]][jtype];
    if (answer[2 * q] <= sc)
      error->all(FLERR,
                 "Pair style hertz/capillary: atom {} is bridged to atom {} at separation "
                 "{:.6g} <= s_c = {:.6g}, but atom {} is not known on the rank of atom {} "
                 "(ghost cutoff {:.6g}); raise it with 'comm_modify cutoff'",
                 (tagint) ubuf(qu[1]).i, (tagint) ubuf(qu[2]).i, answer[2 * q], sc,
                 (tagint) ubuf(qu[2]).i, (tagint) ubuf(qu[1]).i,
                 std::max(comm->cutghostuser, neighbor->cutneighmax));
  }

  // book this rank's halves
  bigint lost = 0;
  for (int q = first / QSIZE; q < (first + nsend) / QSIZE; q++) {
    const double *qu = &all[QSIZE * q];
    BridgeRecord &rec = records[(int) qu[0]];
    const int jtype = (int) answer[2 * q + 1];
    rec.ruptured += 0.5;
    if (jtype < 1)
      lost++;    // the partner exists nowhere: deleted
    else
      rec.dissipated += 0.5 * Wetgran::bridge_energy(fcap[(int) qu[3]][jtype], answer[2 * q]);
  }
  bigint lostall = lost;
  if (comm->nprocs > 1) MPI_Allreduce(&lost, &lostall, 1, MPI_LMP_BIGINT, MPI_SUM, world);
  return lostall;
}

/* ----------------------------------------------------------------------
   local index of atom ID t through the atom map, or -1.  The ID of a
   deleted atom may lie beyond the map's range (the map shrinks when the
   largest IDs are deleted, and a restart sizes it anew), and the map may
   keep the index of a deleted atom, now another atom's
------------------------------------------------------------------------- */

int FixBridgeStore::mapped(tagint t) const
{
  if (t < 1 || (atom->map_style == Atom::MAP_ARRAY && t > atom->map_tag_max)) return -1;
  const int j = atom->map(t);
  return (j >= 0 && atom->tag[j] == t) ? j : -1;
}

/* ----------------------------------------------------------------------
   index of the image of atom ID t closest to owned atom i, or -1 if this
   rank does not hold it; without an atom map, a linear search (this path
   runs only when a partner left the neighbor list within one step)
------------------------------------------------------------------------- */

int FixBridgeStore::closest_partner(int i, tagint t)
{
  if (atom->map_style != Atom::MAP_NONE) {
    const int j = mapped(t);
    return (j < 0) ? -1 : domain->closest_image(i, j);
  }
  double **x = atom->x;
  const tagint *tag = atom->tag;
  const int nall = atom->nlocal + atom->nghost;
  int best = -1;
  double bestsq = 0.0;
  for (int j = 0; j < nall; j++) {
    if (tag[j] != t) continue;
    const double dx = x[i][0] - x[j][0], dy = x[i][1] - x[j][1], dz = x[i][2] - x[j][2];
    const double rsq = dx * dx + dy * dy + dz * dz;
    if (best < 0 || rsq < bestsq) {
      best = j;
      bestsq = rsq;
    }
  }
  return best;
}
