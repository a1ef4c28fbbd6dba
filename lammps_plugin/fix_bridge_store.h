/* -*- c++ -*- ----------------------------------------------------------
   wetgran - per-atom store of capillary bridges

   Internal fix created by pair style hertz/capillary.  Every owned atom
   carries the atom IDs of the partners it has a bridge with, plus its
   share of the cumulative bridge counters.  Because the store is keyed
   by atom ID and travels with the atom (exchange, sort, restart), it is
   independent of neighbor-list indices: rebuilds, box flips of
   fix deform and migration between MPI ranks leave it intact.
------------------------------------------------------------------------- */

#ifndef WETGRAN_FIX_BRIDGE_STORE_H
#define WETGRAN_FIX_BRIDGE_STORE_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

struct BridgeRecord {
  std::vector<tagint> partners;    // IDs of atoms bridged to this atom
  // this atom's half of every event it took part in
  double formed = 0.0;        // bridges formed
  double ruptured = 0.0;      // bridges ruptured
  double dissipated = 0.0;    // energy dissipated by ruptures
};

class FixBridgeStore : public Fix {
 public:
  static constexpr const char *STYLE = "HERTZ_CAPILLARY_BRIDGES";
  static constexpr int NHEADER = 5;    // size, formed, ruptured, dissipated, count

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
  double memory_usage() override;

  // largest partner list of an owned atom: sizes Comm's exchange buffer
  void ensure_maxexchange(int maxpartners);

  std::vector<BridgeRecord> records;    // indexed by local atom index

 private:
  int pack_record(int, double *) const;
  int unpack_record(int, const double *);
};

}    // namespace LAMMPS_NS

#endif
