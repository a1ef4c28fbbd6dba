/* -*- c++ -*- ----------------------------------------------------------
   wetgran - LAMMPS plugin ABI

   The PyPI LAMMPS wheel does not ship lammpsplugin.h.  This header
   declares the small, stable C interface that LAMMPS' "plugin load"
   command expects from a shared object: an extern "C" function
   lammpsplugin_init(lmp, handle, regfunc) that fills one descriptor per
   style and hands it to the registration callback.  The layout must
   match LAMMPS' own descriptor (version 2 of the plugin interface,
   LAMMPS >= 8Apr2021).
------------------------------------------------------------------------- */

#ifndef WETGRAN_LAMMPSPLUGIN_ABI_H
#define WETGRAN_LAMMPSPLUGIN_ABI_H

extern "C" {

typedef void *(lammpsplugin_factory1)(void *);
typedef void *(lammpsplugin_factory2)(void *, int, char **);

typedef struct {
  const char *version;    // LAMMPS version string the plugin was compiled for
  const char *style;      // "pair", "fix", ...
  const char *name;       // style name as used in input scripts
  const char *info;       // one-line description printed when loading
  const char *author;
  union {
    lammpsplugin_factory1 *v1;    // pair, bond, ..., command: (LAMMPS *)
    lammpsplugin_factory2 *v2;    // fix, compute, region: (LAMMPS *, narg, arg)
  } creator;
  void *handle;    // DSO handle passed to lammpsplugin_init()
} lammpsplugin_t;

typedef void (*lammpsplugin_regfunc)(lammpsplugin_t *, void *);

void lammpsplugin_init(void *lmp, void *handle, void *regfunc);
}

#endif
