//! l2e-planner: the planner service. Not built yet: the Manhattan and RRT* planners and their gRPC server are issue 3.
