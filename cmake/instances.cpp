// SPDX-License-Identifier: MIT
// The explicit instantiations the tests share (plare_test_instances, cmake/plare_testing.cmake):
// compiled once per build, while every test translation unit sees PLARE_EXTERN_TEMPLATES and
// so only declares them. mlp_policy's forward, backward and act are most of the machine code of
// a test that trains (measured on test_learn_units' translation unit: 42.6 user-s to compile
// with them, 15.8 s without; this file: 35.7 s for float and double, once).
#include <plare/nn/mlp_policy.hpp>

PLARE_BEGIN_NAMESPACE
template class mlp_policy<float>;
template class mlp_policy<double>;
PLARE_END_NAMESPACE
