"""`rths_common.compiled`, by the name the engine's kernels import it under (it moved below every package).

It moved unchanged, so that the sim backend's virtual rig (`rths_stewart.rig_twin`) compiles with
the one helper too; its text, and so every kernel's cache stamp, is what it was.
"""

from __future__ import annotations

from rths_common.compiled import PHYSICS, callees, compiled, compiled_tree, digest

__all__ = ['PHYSICS', 'callees', 'compiled', 'compiled_tree', 'digest']
