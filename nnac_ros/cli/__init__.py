"""The ``nnac`` command line: the entry point (:mod:`.main`) and its commands."""
