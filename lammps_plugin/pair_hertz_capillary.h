/* -*- c++ -*- ----------------------------------------------------------
   wetgran - pair style hertz/capillary

   Hertz-like repulsion C_ij delta^n (Eq. 3) plus the hysteretic minimal
   capillary bridge: a bridge forms on contact, pulls with constant force
   Fc and ruptures beyond s_c = eps/Fc, dissipating eps.
------------------------------------------------------------------------- */

#ifndef WETGRAN_PAIR_HERTZ_CAPILLARY_H
#define WETGRAN_PAIR_HERTZ_CAPILLARY_H

#include "pair.h"

#include "hertz_capillary_law.h"
#include "kernel_isa.h"

#include <string>
#include <utility>
#include <vector>

namespace LAMMPS_NS {

class PairHertzCapillary : public Pair {
 public:
  // entries of pvector, read by compute pair
  enum { NBRIDGES, NRUPTURED, NFORMED, EDISSIPATED, MAXOVERLAP, NEXTRA };

  PairHertzCapillary(class LAMMPS *);
  ~PairHertzCapillary() override;

  void compute(int, int) override;
  void settings(int, char **) override;
  void coeff(int, char **) override;
  void init_style() override;
  double init_one(int, int) override;
  void reinit() override;
  void setup() override;

  void write_restart(FILE *) override;
  void read_restart(FILE *) override;
  void write_restart_settings(FILE *) override;
  void read_restart_settings(FILE *) override;
  void write_data(FILE *) override;
  void write_data_all(FILE *) override;

  double single(int, int, int, int, double, double, double, double &) override;
  void *extract(const char *, int &) override;
  double memory_usage() override;

 protected:
  double exponent;    // n of Eq. (3a)

  double **hardness;    // C, Eq. (3b)
  double **fcap;        // bridge force Fc
  double **ecap;        // rupture energy eps
  double **scrit;       // rupture distance s_c = eps/Fc (0: no bridges)
  double **cut;         // R_i,max + R_j,max + s_c
  bool flip_remap;      // create fix flip/remap (exact remap v at box flips)

  std::vector<double> maxrad;      // largest radius per atom type
  bool check_radius_every_step;    // fix adapt may change radii during the run

  class FixBridgeStore *store;    // the bridges and their history
  std::string store_id;           // its fix ID, one per instance (store_name)
  int instance_index() const;
  static std::string store_name(int);

  // newton on: a half list with each pair once; the store sends the bridge
  // events of ghost atoms to their owners
  bool newton_list;
  double maxoverlap;    // largest overlap of this rank at the last energy step

  // per owned atom, bridge events of the last force evaluation, for fix
  // nve/gear reset_at_events: 1 if a bridge of the atom formed or ruptured;
  // kept only once requested through extract("bridge_event")
  bool track_events;
  int *atomevent;
  int maxevent;
  void clear_events();

  void allocate();
  void compute_maxrad();
  void check_radii() const;
  void check_box();
  void tally_pvector();
  void map_bridges_to_list();
  void check_coefficients(double, double, double, const std::string &,
                          char **text = nullptr) const;

  // the pair loop of this run, chosen once after init (choose_kernel): by
  // the exponent, the dimension, whether every type pair has the same
  // coefficients (UNI: no per-pair type lookup), and the instruction set;
  // kernel[evflag]
  using Kernel = void (PairHertzCapillary::*)();
  Kernel kernel[2];
  bool kernel_stale;
  Wetgran::Isa isa;
  std::string kernel_note;    // the choice last written to the log
  void choose_kernel();
  template <int EVFLAG, int DIM, int UNI> Kernel pick() const;
  template <Wetgran::Exponent E, int EVFLAG, int DIM, int UNI> Kernel pick_isa() const;
  template <Wetgran::Exponent E, int EVFLAG, int DIM, int UNI>
  WETGRAN_ALWAYS_INLINE void eval_body();
  template <Wetgran::Exponent E, int EVFLAG, int DIM, int UNI> void eval();
  template <Wetgran::Exponent E, int EVFLAG, int DIM, int UNI>
  WETGRAN_TARGET_X86_64_V3 void eval_x86_64_v3();
};

}    // namespace LAMMPS_NS

#endif
