"""mi_local: the classic empirical lighting models as Mitsuba 3 plugins.

Importing this package first chooses a working libLLVM for drjit (see
:mod:`mi_local._llvm`), then imports mitsuba. Call :func:`register` to set a
variant and make the plugins (``lambert``, ``phong``, ``blinnphong``, ...)
available to ``mi.load_file`` / ``mi.load_dict``.
"""

from mi_local import _llvm

LLVM_PATH = _llvm.configure()

import drjit  # noqa: E402,F401  (after the LLVM choice, on purpose)
import mitsuba  # noqa: E402,F401

from mi_local.registry import DEFAULT_VARIANT, register  # noqa: E402

__version__ = "0.1.0"
__all__ = ["register", "DEFAULT_VARIANT", "LLVM_PATH", "__version__"]
