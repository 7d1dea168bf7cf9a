"""The internal constant names of lyapforce: every ALL_CAPS attribute of every module.

No output a person reads (command-line text or JSON, the documentation's generated pages) may
contain one (issue 15: ``SYNTHESIS_LMI_MARGIN``, ``BRANCH_NAMES``, ``SUGGESTED_WORKSPACES`` ...).
"""

from __future__ import annotations

import functools
import importlib
import pkgutil
import re

import lyapforce

#: How a constant is spelled: upper case, digits and underscores, at least four characters.
CONSTANT = re.compile(r"[A-Z][A-Z0-9_]{3,}")

#: Upper-case words the outputs write on purpose (verdicts), which are not constants' names
#: here; listed so that a module that one day names a constant like one is still checked for
#: every other name.
WORDS = frozenset({"CERTIFIED", "WARNING", "UNSTABLE", "DIFFERS", "NOT"})


@functools.lru_cache(maxsize=1)
def constant_names() -> frozenset[str]:
    """Every ALL_CAPS module attribute of the lyapforce package (``__main__`` is not imported)."""
    names: set[str] = set()
    for info in pkgutil.walk_packages(lyapforce.__path__, "lyapforce."):
        if info.name.endswith("__main__"):
            continue
        module = importlib.import_module(info.name)
        names |= {n for n in vars(module) if CONSTANT.fullmatch(n)}
    return frozenset(names - WORDS)


def found_in(text: str) -> set[str]:
    """The constant names that occur in ``text`` as whole words."""
    return set(re.findall(r"(?<![A-Za-z0-9_])[A-Z][A-Z0-9_]{3,}(?![A-Za-z0-9_])", text)) & constant_names()
