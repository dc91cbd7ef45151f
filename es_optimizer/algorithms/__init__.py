"""ROS-free evolution strategies behind one ask/tell interface.

``make(name, num_params, **options)`` builds one, ``names()`` lists them.
"""

from es_optimizer.algorithms.registry import make, names, register

__all__ = ["make", "names", "register"]
