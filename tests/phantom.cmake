# Analytic phantoms: exact line integrals against quadrature, sampling against projection.
fvr_test(test_phantom LIBS fvr_phantom fvr_common SOURCES test_phantom.cpp LABELS cpu)
