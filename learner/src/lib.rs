//! l2e-learner: the SAC learner on libtorch. Not built yet: SAC, gSDE, weight publication and checkpoints are issue 5.
