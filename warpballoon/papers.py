"""The three papers warpballoon reproduces, by the names the code and the figures use
("seed 000" …; the texts are in the repository's ``shared/seeds``)."""

PAPERS = {  # full titles
    "000": "Rigid-Flexible Contact Analysis of an Inflated Membrane Balloon with Various Contact Conditions",
    "001": "Finite element analysis of the interaction between high-compliant balloon catheters and "
           "non-cylindrical vessel structures: towards tactile sensing balloon catheters",
    "002": "Al-Bahkali, Erchiqui, Moatamedi, Souli: Deployment of a Neo-Hookean membrane: experimental and "
           "numerical analysis",
}
SHORT = {  # short enough for a figure's title line
    "000": "balloon between plates, contact conditions",
    "001": "balloon catheters in a wrinkled lumen",
    "002": "deployment of a neo-Hookean membrane",
}


def cite(seed: str, where: str = "") -> str:
    """``seed 001 Fig. 5 (balloon catheters in a wrinkled lumen)``, for a figure's title line."""
    return f"seed {seed}{' ' + where if where else ''} ({SHORT[seed]})"
