"""The rig layer: the MJCF model of a rig and its edits (:mod:`.rig`), the generic closed-chain
solver (:mod:`.closed_chain`) and passive joint moments (:mod:`.passive`). Imports only the base
modules (:mod:`fesmj.errors`, :mod:`fesmj.kernel`) and the model files."""
