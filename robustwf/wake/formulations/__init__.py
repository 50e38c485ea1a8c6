"""The registered wake formulations, one module each.

Every module defines ``FORMULATION``, a :class:`robustwf.wake.formulation.Formulation`, and is
named in :data:`robustwf.wake.registry.FORMULATION_MODULES`.
"""
