"""Everything that talks to OpenSim, kept apart from the core.

OpenSim 4.6 from PyPI bundles its own libcasadi, so OpenSim and CasADi never share a process:
``bridge`` (CasADi side) runs ``worker`` (OpenSim side) in a subprocess and exchanges arrays
(JSON in, NPZ out). ``moco_model`` builds OpenSim/Moco models from our model files (worker side);
``moco`` is our side of the Moco comparison (its inputs, the 1 ms re-scoring). The importers
(``osim_import``, ``osim_import_3d``) run on the OpenSim side and never import CasADi; ``check_model``
and ``check_model_3d`` compare a model file with OpenSim through the bridge. Nothing outside this
folder and the command line imports it.
"""


def import_opensim():
    """The ``opensim`` module, with its log file switched off: OpenSim otherwise appends to an
    ``opensim.log`` in the folder of every model file it loads (the user's folder)."""
    import opensim

    opensim.Logger.removeFileSink()
    return opensim
