/* ----------------------------------------------------------------------
   wetgran - plugin registration: pair style hertz/capillary, its
   internal bridge store, fix flip/remap and fix nve/gear
------------------------------------------------------------------------- */

#include "lammpsplugin_abi.h"

#include "fix_bridge_store.h"
#include "fix_flip_remap.h"
#include "fix_nve_gear.h"
#include "pair_hertz_capillary.h"

#ifndef WETGRAN_LAMMPS_VERSION
#define WETGRAN_LAMMPS_VERSION nullptr
#endif

#ifndef WETGRAN_VERSION
#define WETGRAN_VERSION "unknown"
#endif

using namespace LAMMPS_NS;

static Pair *pair_creator(LAMMPS *lmp)
{
  return new PairHertzCapillary(lmp);
}

static Fix *store_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixBridgeStore(lmp, argc, argv);
}

static Fix *flip_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixFlipRemap(lmp, argc, argv);
}

static Fix *gear_creator(LAMMPS *lmp, int argc, char **argv)
{
  return new FixNVEGear(lmp, argc, argv);
}

extern "C" void lammpsplugin_init(void *lmp, void *handle, void *regfunc)
{
  auto register_plugin = (lammpsplugin_regfunc) regfunc;
  lammpsplugin_t plugin;

  plugin.version = WETGRAN_LAMMPS_VERSION;
  plugin.style = "pair";
  plugin.name = "hertz/capillary";
  plugin.info = "wetgran hertz/capillary pair style v" WETGRAN_VERSION;
  plugin.author = "wetgran developers";
  plugin.creator.v1 = (lammpsplugin_factory1 *) &pair_creator;
  plugin.handle = handle;
  (*register_plugin)(&plugin, lmp);

  plugin.style = "fix";
  plugin.name = FixBridgeStore::STYLE;
  plugin.info = "wetgran capillary bridge store (internal) v" WETGRAN_VERSION;
  plugin.creator.v2 = (lammpsplugin_factory2 *) &store_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.name = FixFlipRemap::STYLE;
  plugin.info = "wetgran exact remap v at fix deform box flips v" WETGRAN_VERSION;
  plugin.creator.v2 = (lammpsplugin_factory2 *) &flip_creator;
  (*register_plugin)(&plugin, lmp);

  plugin.name = FixNVEGear::STYLE;
  plugin.info = "wetgran fifth-order Gear predictor-corrector v" WETGRAN_VERSION;
  plugin.creator.v2 = (lammpsplugin_factory2 *) &gear_creator;
  (*register_plugin)(&plugin, lmp);
}
