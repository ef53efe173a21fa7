"""Amaranth hardware generated from the one datapath description.

:mod:`~fbagen.hdl.schedule` (the cycle schedule) is plain Python; the
``[hdl]`` design-file table and the :class:`~fbagen.config.Architecture` enum
are the schema's (:mod:`fbagen.config.schema`); :mod:`~fbagen.hdl.core` builds
the :class:`~fbagen.hdl.core.ControllerCore` component with Amaranth.
"""
