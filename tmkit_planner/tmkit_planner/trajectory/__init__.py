"""The plan in time (ROS-free): joint limits (:mod:`.limits`), time parameterization
(:mod:`.timing`), the controller's interpolation rule (:mod:`.interp`), timing whole plans
(:mod:`.timeplan`) and checks of timed trajectories (:mod:`.trajcheck`)."""
