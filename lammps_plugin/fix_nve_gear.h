/* -*- c++ -*- ----------------------------------------------------------
   wetgran - fix nve/gear: fifth-order Gear predictor-corrector (NVE)

   Translational NVE integration of Eq. (4) of the paper with the
   six-value Gear predictor-corrector, one force evaluation per step:
   predict in initial_integrate, correct in final_integrate.  atom->x is
   r_0 and atom->v is r_1/dt; the fix stores r_2..r_5 per atom and moves
   them with the atoms (exchange, sort, restart).
------------------------------------------------------------------------- */

#ifndef WETGRAN_FIX_NVE_GEAR_H
#define WETGRAN_FIX_NVE_GEAR_H

#include "fix.h"

#include "kernel_isa.h"

namespace LAMMPS_NS {

class FixNVEGear : public Fix {
 public:
  static constexpr const char *STYLE = "nve/gear";
  static constexpr int NDERIV = 12;        // r_2..r_5, 3 components each
  static constexpr int VALID = NDERIV;     // column: 1 once r_2 was set from a force
  static constexpr int NCOL = NDERIV + 1;

  FixNVEGear(class LAMMPS *, int, char **);
  ~FixNVEGear() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void initial_integrate(int) override;
  void final_integrate() override;
  void reset_dt() override;

  void write_restart(FILE *) override;
  void restart(char *) override;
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

 private:
  double **hist;     // per atom: r_2, r_3, r_4, r_5 (x y z each), valid flag
  double dt_hist;    // time step the stored derivatives are scaled with (0: none yet)
  bool unstarted;    // some local atom may lack its derivatives (set_arrays)
  bool reset_at_events;    // zero r_3..r_5 of atoms with a bridge event (keyword)
  bool planar;             // 2D under fix enforce2d: z not integrated
  class Pair *capillary;   // pair hertz/capillary, source of the event flags

  void check_integrators();
  void rescale(double);
  void start_atoms();
  double half_dt2_over_m(int, double) const;
  bool enforced_planar() const;

  // the per-step loops, for NDIM = 2 (planar) or 3 components, in a
  // baseline and an x86-64-v3 copy (kernel_isa.h), chosen in init()
  Wetgran::Isa isa;
  bool isa_noted;    // the choice was written to the log
  template <int NDIM> WETGRAN_ALWAYS_INLINE void predict_body();
  template <int NDIM> WETGRAN_ALWAYS_INLINE void correct_body(const int *);
  template <int NDIM> void predict();
  template <int NDIM> void correct(const int *);
  template <int NDIM> WETGRAN_TARGET_X86_64_V3 void predict_x86_64_v3();
  template <int NDIM> WETGRAN_TARGET_X86_64_V3 void correct_x86_64_v3(const int *);
};

}    // namespace LAMMPS_NS

#endif
