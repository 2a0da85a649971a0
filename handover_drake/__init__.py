"""handover_drake: a UR5e hands a person the object they ask for, the way they want it.

Gaze picks out where, language picks out what and which part; the system selects
the object, plans a grasp that leaves the person's part free and presents it.
Simulated in Drake; see docs/ARCHITECTURE.md for the Diagram and its ports.
"""

__version__ = "0.1.0"
