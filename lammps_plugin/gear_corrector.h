/* -*- c++ -*- ----------------------------------------------------------
   wetgran - fifth-order Gear predictor-corrector for r'' = f(r)/m

   Pure inline functions on the Nordsieck vector of one coordinate,
   r_k = dt^k / k! d^k r / dt^k for k = 0..5 (the "six-value" Gear
   method).  The predictor is the Taylor series (Pascal triangle); the
   corrector distributes the mismatch between the acceleration at the
   predicted position and the predicted r_2 with Gear's coefficients for
   second-order equations whose force depends on positions only.

   C. W. Gear, Numerical Initial Value Problems in Ordinary Differential
   Equations (Prentice-Hall, 1971); M. P. Allen and D. J. Tildesley,
   Computer Simulation of Liquids (Oxford, 1987/2017), Sec. 3.2 and
   Appendix E.  Paper: integration of Eq. (4).
------------------------------------------------------------------------- */

#ifndef WETGRAN_GEAR_CORRECTOR_H
#define WETGRAN_GEAR_CORRECTOR_H

namespace Wetgran {

// number of stored values r_0 .. r_5
constexpr int GEAR_ORDER = 6;

// corrector coefficients c_0 .. c_5 (Gear 1971, Table for q = 5, r'' = f(r))
constexpr double GEAR_C[GEAR_ORDER] = {3.0 / 16.0, 251.0 / 360.0, 1.0,
                                       11.0 / 18.0, 1.0 / 6.0,     1.0 / 60.0};

// predictor: r_k <- sum_{j >= k} binom(j, k) r_j  (Taylor series to dt^5)
inline void gear_predict(double r[GEAR_ORDER])
{
  r[0] += r[1] + r[2] + r[3] + r[4] + r[5];
  r[1] += 2.0 * r[2] + 3.0 * r[3] + 4.0 * r[4] + 5.0 * r[5];
  r[2] += 3.0 * r[3] + 6.0 * r[4] + 10.0 * r[5];
  r[3] += 4.0 * r[4] + 10.0 * r[5];
  r[4] += 5.0 * r[5];
}

// mismatch Delta = dt^2/2 a(r_0^p) - r_2^p, a = f/m at the predicted position
inline double gear_mismatch(double half_dt2_accel, const double r[GEAR_ORDER])
{
  return half_dt2_accel - r[2];
}

// corrector: r_k <- r_k^p + c_k Delta
inline void gear_correct(double r[GEAR_ORDER], double delta)
{
  for (int k = 0; k < GEAR_ORDER; ++k) r[k] += GEAR_C[k] * delta;
}

// a change of time step dt -> q dt rescales r_k by q^k
inline void gear_rescale(double r[GEAR_ORDER], double q)
{
  double qk = 1.0;
  for (int k = 1; k < GEAR_ORDER; ++k) {
    qk *= q;
    r[k] *= qk;
  }
}

}    // namespace Wetgran

#endif
