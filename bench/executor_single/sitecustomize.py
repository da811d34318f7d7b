"""
Bench only (``bench_lockstep.py --executor single``): nodes spin a SingleThreadedExecutor.

With this directory first on PYTHONPATH, Python imports this module at the start of every process
of the run (supervisor and nodes); it sets the default executor of ``cg_common.ros_node.run``
through ``set_default_executor`` (the graph's EventsExecutor otherwise). The runtime code has no
switch of its own.
"""
try:
    from cg_common.ros_node import set_default_executor
    from rclpy.executors import SingleThreadedExecutor
except ImportError:  # a process without the workspace: nothing to switch
    pass
else:
    set_default_executor(SingleThreadedExecutor)
