"""What was seen by looking at the figures (by hand), quoted in the report with the run it was written for.

The report says whether the current run matches that one (same prior, view within 10°); if not, the
paragraph is flagged for re-checking rather than silently kept.
"""

OBSERVATIONS: dict[str, dict] = {
    "drawn": {
        "prior": "07_12",
        "azimuth": -83.0,
        "text": (
            "In every frame the level-1 points (red +) sit on the drawn markers (black dots): the attachment "
            "points are exact in the image. The collision volumes (purple outlines) are built around those points "
            "and follow the painted limbs; around the torso they are wider than the painted shirt, and in frames "
            "2-4, where the arms cross the shirt, the spheres at the shoulders and elbows overlap it. The level-3 "
            "skeleton (coloured lines) now follows the drawing too: its thigh and shin lines run along the painted "
            "legs in every frame, also in the crouched stride of frame 2 and where the far knee is raised high in "
            "frame 8 (the far thigh lies level along the drawn thigh and the shin drops to the drawn foot, which "
            "the prior's walk never does), and its arm lines end at the drawn wrists. What is left is small: the "
            "skeleton has one length per segment for the whole sequence, so where the artist drew a limb longer "
            "or shorter than usual a line stops a few pixels short of its marker or runs a little past it (the "
            "elbows, about 3 px; Watercolor-Man's worst joint is 3.1 px RMS)."
        ),
    },
}
