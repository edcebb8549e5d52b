//! l2e-tests: helpers shared by the cross-process integration tests in `tests/tests/`.
