//! l2e-replay: the sharded replay server. Not built yet: storage, relabelling on insert, sampling and the WAL are issue 4.
