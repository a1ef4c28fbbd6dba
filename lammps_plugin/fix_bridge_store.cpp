/* ----------------------------------------------------------------------
   wetgran - per-atom store of capillary bridges
------------------------------------------------------------------------- */

#include "fix_bridge_store.h"

#include "atom.h"
#include "error.h"

#include <algorithm>

using namespace LAMMPS_NS;
using namespace FixConst;

/* ---------------------------------------------------------------------- */

FixBridgeStore::FixBridgeStore(LAMMPS *lmp, int narg, char **arg) : Fix(lmp, narg, arg)
{
  if (narg != 3)
    error->all(FLERR, "Fix {} is internal to pair style hertz/capillary: do not define it", STYLE);

  restart_peratom = 1;
  create_attribute = 1;
  maxexchange_dynamic = 1;
  maxexchange = NHEADER;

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
  if (delflag)
    records[j] = std::move(records[i]);
  else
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
  maxexchange = std::max(maxexchange, NHEADER + maxpartners);
}

/* ----------------------------------------------------------------------
   record layout: size, formed, ruptured, dissipated, count, IDs...
------------------------------------------------------------------------- */

int FixBridgeStore::pack_record(int i, double *buf) const
{
  const BridgeRecord &rec = records[i];
  const int n = NHEADER + (int) rec.partners.size();
  buf[0] = n;
  buf[1] = rec.formed;
  buf[2] = rec.ruptured;
  buf[3] = rec.dissipated;
  buf[4] = rec.partners.size();
  for (std::size_t k = 0; k < rec.partners.size(); ++k) buf[NHEADER + k] = ubuf(rec.partners[k]).d;
  return n;
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::unpack_record(int i, const double *buf)
{
  BridgeRecord &rec = records[i];
  rec.formed = buf[1];
  rec.ruptured = buf[2];
  rec.dissipated = buf[3];
  const int count = (int) buf[4];
  rec.partners.resize(count);
  for (int k = 0; k < count; ++k) rec.partners[k] = (tagint) ubuf(buf[NHEADER + k]).i;
  maxexchange = std::max(maxexchange, NHEADER + count);
  return NHEADER + count;
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::pack_exchange(int i, double *buf)
{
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
  return NHEADER + (int) records[i].partners.size();
}

/* ---------------------------------------------------------------------- */

int FixBridgeStore::maxsize_restart()
{
  std::size_t maxp = 0;
  for (int i = 0; i < atom->nlocal; i++) maxp = std::max(maxp, records[i].partners.size());
  return NHEADER + (int) maxp;
}

/* ---------------------------------------------------------------------- */

double FixBridgeStore::memory_usage()
{
  double bytes = (double) records.capacity() * sizeof(BridgeRecord);
  for (const auto &rec : records) bytes += (double) rec.partners.capacity() * sizeof(tagint);
  return bytes;
}
