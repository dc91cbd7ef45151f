"""ROS-free evolution strategies behind one ask/tell interface.

``make(name, num_params, **options)`` builds one, ``names()`` lists them. Modules are imported
on ``make`` only, so listing the names does not import ``cma``.
"""

from es_optimizer.algorithms.registry import make, names, register

register("openai_es", "es_optimizer.algorithms.openai_es:OpenAIES")
register("cma_es", "es_optimizer.algorithms.cma_es:CMAES")
register("xnes", "es_optimizer.algorithms.xnes:XNES")
register("snes", "es_optimizer.algorithms.snes:SNES")

__all__ = ["make", "names", "register"]
