#pragma once
// Every tolerance of the test suite, in one place, with the reason for its value.
namespace fvr::test::tol {

// float32 FFTs of size n have relative L2 rounding error ~ 1e-7 * log2(n) per transform; a
// 3D forward + 2D inverse transform with exact on-grid sampling stays well under 1e-5.
constexpr double kAxisAligned = 1e-5;

}  // namespace fvr::test::tol
