/* -*- c++ -*- ----------------------------------------------------------
   wetgran - per-atom store of capillary bridges

   Internal fix created by pair style hertz/capillary.  Every owned atom
   carries the atom IDs of the partners it has a bridge with, plus its
   share of the cumulative bridge counters.  Because the store is keyed
   by atom ID and travels with the atom (exchange, sort, restart), it is
   independent of neighbor-list indices: rebuilds, box flips of
   fix deform and migration between MPI ranks leave it intact.

   The store is also the bridges' history in the sense of LAMMPS's
   fix neigh/history: it maps the bridges onto the pair style's neighbor
   list at every build (one flag per list slot), books the ruptures of
   bridges whose pair left the list, and with newton on carries the bridge
   events of ghost atoms to their owners (reverse communication).

   Atom IDs that change (delete_atoms compress yes, reset_atoms id) are
   followed: every record keeps the ID its atom had when the store last
   checked, and follow_ids() translates the partner IDs.  The counters of
   a deleted atom are kept on its rank (departed), so the cumulative
   counts and the dissipated energy do not drop when atoms are deleted.
------------------------------------------------------------------------- */

#ifndef WETGRAN_FIX_BRIDGE_STORE_H
#define WETGRAN_FIX_BRIDGE_STORE_H

#include "fix.h"

#include <algorithm>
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
  int pack_reverse_comm(int, int, double *) override;
  void unpack_reverse_comm(int, int *, double *) override;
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

  // after a build of list (newton: a half list with newton on): flags per
  // list slot; fc, sc: the pair style's Fc and s_c per type pair; collective
  void map_to_list(class NeighList *list, bool newton, double **fc, double **sc);

  // bridge bookkeeping of one owned atom; each atom of a pair books half of
  // every event, so sums over atoms count each event once
  static void add_bridge(BridgeRecord &rec, tagint partner, double half,
                         std::size_t &maxpartners)
  {
    rec.partners.push_back(partner);
    rec.formed += half;
    maxpartners = std::max(maxpartners, rec.partners.size());
  }
  static void remove_bridge(BridgeRecord &rec, tagint partner, double ediss)
  {
    auto &p = rec.partners;
    auto it = std::find(p.begin(), p.end(), partner);
    if (it != p.end()) {
      *it = p.back();
      p.pop_back();
    }
    rec.ruptured += 0.5;
    rec.dissipated += ediss;
  }

  // newton on: an event of ghost atom j with owned partner ID partner, for
  // the owner of j (send_ghost_events, collective, once per force evaluation)
  void add_ghost_event(int j, tagint partner, int formed, double ediss);
  void send_ghost_events();

  std::vector<BridgeRecord> records;    // indexed by local atom index
  BridgeCounters departed;              // counters of atoms deleted on this rank

  std::vector<char> flags;        // bridge flag per neighbor-list slot
  std::vector<bigint> slot;       // first slot of each owned atom in flags
  bigint flags_build = -1;        // neighbor->ncalls when flags were mapped
  std::size_t event_maxpartners = 0;    // largest partner list after received events
  int *events = nullptr;          // per owned atom: 1 at an event (nullptr: not kept)
  bool lost_warned = false;       // the lost-partner warning was printed

 private:
  int pack_record(int, double *) const;
  int unpack_record(int, const double *);

  bool newton_list = false;
  double **fcap = nullptr;     // of the pair style, set by map_to_list()
  double **scrit = nullptr;

  // newton on: a pair with a ghost atom is seen on one rank only, so bridge
  // events of ghost atoms are sent to their owners (reverse comm), and so
  // are the bridges found at list builds
  enum { COMM_FOUND, COMM_EVENTS } comm_mode = COMM_EVENTS;
  struct GhostEvent {
    tagint partner;    // ID of the owned atom of the pair
    double ediss;      // rupture: the ghost's half of the dissipated energy
    int formed;        // 1: bridge formed, 0: ruptured
    int next;          // next event of the same atom, -1: none
  };
  std::vector<GhostEvent> ghost_events;
  std::vector<int> event_head;       // per atom index, first event or -1
  std::vector<int> event_touched;    // atom indices with events
  std::vector<int> found;            // bridges seen per atom at a list build
  void apply_event(int, tagint, int, double);
  void resolve_unseen(int, std::vector<double> &);
  bigint rupture_unknown(const std::vector<double> &);
  int closest_partner(int, tagint);
  int mapped(tagint) const;
};

}    // namespace LAMMPS_NS

#endif
