/* -*- c++ -*- ----------------------------------------------------------
   wetgran - per-atom store of capillary bridges

   Internal fix created by pair style hertz/capillary.  Every owned atom
   carries the atom IDs of the partners it has a bridge with, plus its
   share of the cumulative bridge counters.  Because the store is keyed
   by atom ID and travels with the atom (exchange, sort, restart), it is
   independent of neighbor-list indices: rebuilds, box flips of
   fix deform and migration between MPI ranks leave it intact.

   Atom IDs that change (delete_atoms compress yes, reset_atoms id) are
   followed: every record keeps the ID its atom had when the store last
   checked, and follow_ids() translates the partner IDs.  The counters of
   a deleted atom are kept on its rank (departed), so the cumulative
   counts and the dissipated energy do not drop when atoms are deleted.
------------------------------------------------------------------------- */

#ifndef WETGRAN_FIX_BRIDGE_STORE_H
#define WETGRAN_FIX_BRIDGE_STORE_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

struct BridgeCounters {
  // this atom's half of every event it took part in
  double formed = 0.0;        // bridges formed
  double ruptured = 0.0;      // bridges ruptured
  double dissipated = 0.0;    // energy dissipated by ruptures
};

struct BridgeRecord : BridgeCounters {
  std::vector<tagint> partners;    // IDs of atoms bridged to this atom
  tagint self = 0;                 // ID of this atom at the last follow_ids(); 0: new atom
  bool exported = false;           // packed for migration to another rank (transient)
};

class FixBridgeStore : public Fix {
 public:
  static constexpr const char *STYLE = "HERTZ_CAPILLARY_BRIDGES";
  // record: size, formed, ruptured, dissipated, count, IDs..., own ID
  static constexpr int NHEADER = 5;

  FixBridgeStore(class LAMMPS *, int, char **);
  ~FixBridgeStore() override;
  int setmask() override;

  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  void set_arrays(int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override;
  int maxsize_restart() override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  double memory_usage() override;

  // largest partner list of an owned atom: sizes Comm's exchange buffer
  void ensure_maxexchange(int maxpartners);

  // translate partner IDs after atom IDs changed; collective; returns the
  // number of bridge ends whose partner was deleted (booked as ruptures
  // without dissipated energy)
  bigint follow_ids();

  std::vector<BridgeRecord> records;    // indexed by local atom index
  BridgeCounters departed;              // counters of atoms deleted on this rank

 private:
  int pack_record(int, double *) const;
  int unpack_record(int, const double *);
};

}    // namespace LAMMPS_NS

#endif
