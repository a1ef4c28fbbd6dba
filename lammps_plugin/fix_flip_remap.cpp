/* ----------------------------------------------------------------------
   wetgran - fix flip/remap
------------------------------------------------------------------------- */

#include "fix_flip_remap.h"

#include "atom.h"
#include "domain.h"
#include "error.h"
#include "modify.h"
#include "update.h"

#include <cstring>

using namespace LAMMPS_NS;
using namespace FixConst;

/* ---------------------------------------------------------------------- */

FixFlipRemap::FixFlipRemap(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), deform(nullptr), nwrapped(0.0)
{
  if (narg != 3)
    error->all(FLERR, "Illegal fix {} command: it takes no arguments, usage: fix ID group {}",
               STYLE, STYLE);
  scalar_flag = 1;
  global_freq = 1;
  extscalar = 0;
}

/* ---------------------------------------------------------------------- */

int FixFlipRemap::setmask()
{
  return POST_INTEGRATE;
}

/* ---------------------------------------------------------------------- */

void FixFlipRemap::init()
{
  deform = nullptr;
  for (auto *fix : modify->get_fix_list())
    if (utils::strmatch(fix->style, "^deform") && fix->force_reneighbor) deform = fix;
  if (update->whichflag == 2)
    error->all(FLERR, "Fix {} is for dynamics: unfix it before minimize", STYLE);
}

/* ----------------------------------------------------------------------
   fix deform requests the reneighboring of a flip step with
   next_reneighbor = that step; on that step, before its pre_exchange,
   wrap every owned atom outside the periodic box as Domain::pbc() does:
   shift by a box vector, update the image flag and, with remap v, add the
   box-edge velocity (Lees-Edwards)
------------------------------------------------------------------------- */

void FixFlipRemap::post_integrate()
{
  if (!deform || deform->next_reneighbor != update->ntimestep) return;

  double **x = atom->x;
  double **v = atom->v;
  const int *mask = atom->mask;
  imageint *image = atom->image;
  const int nlocal = atom->nlocal;
  const double *h = domain->h;
  const double *h_rate = domain->h_rate;
  const bool vremap = domain->deform_vremap;
  const int vbit = domain->deform_groupbit;
  const int periodic[3] = {domain->xperiodic, domain->yperiodic,
                           domain->dimension == 3 ? domain->zperiodic : 0};
  // box vector and edge velocity of each periodic direction (Voigt order of h)
  const double shift[3][3] = {{h[0], 0.0, 0.0}, {h[5], h[1], 0.0}, {h[4], h[3], h[2]}};
  const double vshift[3][3] = {
      {h_rate[0], 0.0, 0.0}, {h_rate[5], h_rate[1], 0.0}, {h_rate[4], h_rate[3], h_rate[2]}};
  const int imgshift[3] = {0, IMGBITS, IMG2BITS};

  double lamda[3];
  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    domain->x2lamda(x[i], lamda);
    for (int d = 0; d < 3; d++) {
      if (!periodic[d]) continue;
      int sign = 0;
      if (lamda[d] < domain->boxlo_lamda[d]) sign = 1;
      else if (lamda[d] >= domain->boxhi_lamda[d]) sign = -1;
      if (!sign) continue;
      for (int k = 0; k < 3; k++) x[i][k] += sign * shift[d][k];
      if (vremap && (mask[i] & vbit))
        for (int k = 0; k < 3; k++) v[i][k] += sign * vshift[d][k];
      imageint idim = (image[i] >> imgshift[d]) & IMGMASK;
      const imageint otherdims = image[i] ^ (idim << imgshift[d]);
      idim = (idim - sign) & IMGMASK;
      image[i] = otherdims | (idim << imgshift[d]);
      if (vremap && (d > 0 || h_rate[0] != 0.0)) nwrapped += 1.0;
    }
  }
}

/* ----------------------------------------------------------------------
   atoms wrapped with a velocity shift at flips so far (all ranks)
------------------------------------------------------------------------- */

double FixFlipRemap::compute_scalar()
{
  double all = 0.0;
  MPI_Allreduce(&nwrapped, &all, 1, MPI_DOUBLE, MPI_SUM, world);
  return all;
}
