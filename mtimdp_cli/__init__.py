"""mtimdp: data-driven interval MDP abstractions and certified reach-avoid controllers.

The library knows nothing of the command line; ``mtimdp_cli.cli`` is a thin layer over it.
"""

__version__ = "0.1.0"
