/* -*- c++ -*- ----------------------------------------------------------
   wetgran - fix flip/remap

   Corrects the Lees-Edwards velocity remap at the box flips of
   fix deform ... remap v flip yes (LAMMPS 22 Jul 2025 and earlier).

   Between two neighbor-list builds an atom that leaves the box through y
   stays outside it; Domain::pbc() wraps it at the next build and, with
   remap v, shifts its velocity by the box-edge velocity.  On a flip,
   FixDeform::pre_exchange() first wraps every atom with Domain::remap(),
   which never touches velocities, so pbc() then finds it inside and the
   shift is lost.  This fix wraps such atoms exactly as pbc() would, with
   the velocity shift, in post_integrate of the flip step: before any
   pre_exchange, whatever the order of the fixes.
------------------------------------------------------------------------- */

#ifndef WETGRAN_FIX_FLIP_REMAP_H
#define WETGRAN_FIX_FLIP_REMAP_H

#include "fix.h"

namespace LAMMPS_NS {

class FixFlipRemap : public Fix {
 public:
  static constexpr const char *STYLE = "flip/remap";

  FixFlipRemap(class LAMMPS *, int, char **);
  int setmask() override;
  void init() override;
  void post_integrate() override;
  double compute_scalar() override;

 private:
  Fix *deform;        // the fix deform whose flips are corrected, or nullptr
  double nwrapped;    // atoms of this rank wrapped with a velocity shift so far
};

}    // namespace LAMMPS_NS

#endif
