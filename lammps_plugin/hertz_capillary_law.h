/* -*- c++ -*- ----------------------------------------------------------
   wetgran - force law of pair style hertz/capillary

   Pure, inline functions of the pair geometry, kept apart from the pair
   loop so that they read like the paper's equations and can be tested
   on their own.  Sign convention: a positive scalar force is repulsive.

   Ebrahimnazhad Rahbari et al., "Direct measurement of yield stress of
   discrete materials", Eqs. (3a), (3b) and the minimal capillary bridge
   of Herminghaus, Adv. Phys. 54, 221 (2005).
------------------------------------------------------------------------- */

#ifndef WETGRAN_HERTZ_CAPILLARY_LAW_H
#define WETGRAN_HERTZ_CAPILLARY_LAW_H

#include <cmath>

namespace Wetgran {

// exponents with a fast path; GENERAL uses std::pow
enum class Exponent { HALF, ONE, THREEHALF, GENERAL };

inline Exponent classify_exponent(double n)
{
  if (n == 0.5) return Exponent::HALF;
  if (n == 1.0) return Exponent::ONE;
  if (n == 1.5) return Exponent::THREEHALF;
  return Exponent::GENERAL;
}

// reduced radius R_i R_j / (R_i + R_j) of Eq. (3b)
inline double reduced_radius(double radi, double radj)
{
  return radi * radj / (radi + radj);
}

// Eq. (3b): C_ij = C sqrt(R_i R_j / (R_i + R_j))
inline double hardness_ij(double C, double reff)
{
  return C * std::sqrt(reff);
}

// Eqs. (3a), (3b): repulsive force C_ij delta^n for an overlap delta > 0,
// with one square root for n = 1/2 and n = 3/2
template <Exponent E> inline double repulsion_force(double C, double reff, double delta, double n)
{
  if constexpr (E == Exponent::HALF) return C * std::sqrt(reff * delta);
  else if constexpr (E == Exponent::ONE) return hardness_ij(C, reff) * delta;
  else if constexpr (E == Exponent::THREEHALF) return C * delta * std::sqrt(reff * delta);
  else return hardness_ij(C, reff) * std::pow(delta, n);
}

// potential of Eq. (3a): C_ij delta^(n+1) / (n+1), given F = C_ij delta^n
inline double repulsion_energy(double force, double delta, double n)
{
  return force * delta / (n + 1.0);
}

// hysteretic bridge rule, applied before forces are computed:
// a bridge forms on contact (s <= 0) and ruptures beyond s_c
enum class BridgeEvent { NONE, FORMED, RUPTURED };

inline BridgeEvent bridge_update(bool &bridged, double s, double sc)
{
  if (bridged) {
    if (s > sc) {
      bridged = false;
      return BridgeEvent::RUPTURED;
    }
  } else if (s <= 0.0 && sc > 0.0) {
    bridged = true;
    return BridgeEvent::FORMED;
  }
  return BridgeEvent::NONE;
}

// minimal capillary bridge: constant attraction Fc, energy Fc s
inline double bridge_force(double fc) { return -fc; }
inline double bridge_energy(double fc, double s) { return fc * s; }

}    // namespace Wetgran

#endif
