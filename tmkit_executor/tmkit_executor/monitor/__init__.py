"""The parts of the monitor (:class:`tmkit_executor.monitoring.Monitor`), free of ROS: its
rules (:mod:`.rules`, the checks of each state), the certification of a span of waiting
states in one step (:mod:`.span`) and its counts (:mod:`.stats`)."""
