/* ----------------------------------------------------------------------
   wetgran - per-atom store of capillary bridges
------------------------------------------------------------------------- */

#include "fix_bridge_store.h"

#include "atom.h"
#include "comm.h"
#include "error.h"

#include <algorithm>
#include <cstring>
#include <unordered_map>
#include <unordered_set>

using namespace LAMMPS_NS;
using namespace FixConst;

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
  for (const auto &rec : records) bytes += (double) rec.partners.capacity() * sizeof(tagint);
  return bytes;
}
