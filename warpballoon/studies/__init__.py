"""Studies of the papers' questions built from the library's parts, one module per seed:
the parameters of a scene read as the library's arguments, its reports and figures, its
identification hooks.  A study may import any library module, never a scene
(:mod:`warpballoon.scenes` imports the studies); what it needs of a scene, such as its
``build``, comes as an argument.
"""
