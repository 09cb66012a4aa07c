"""What was seen by looking at the figures (by hand), quoted in the report with the run it was written for.

The report says whether the current run matches that one (same prior, view within 10°); if not, the
paragraph is flagged for re-checking rather than silently kept.
"""

OBSERVATIONS: dict[str, dict] = {
    "drawn": {
        "prior": "07_03",
        "azimuth": -96.0,
        "text": (
            "In every frame the level-1 points (red +) sit on the drawn markers (black dots): the attachment "
            "points are exact in the image. The collision volumes (purple outlines) are built around those points, "
            "so they follow the painted limbs: the thighs and shins lie over the green trousers and red stockings, "
            "also where a knee is raised high (frames 2, 5, 6 and 10); the torso's outline is wider than the painted "
            "shirt. The level-3 skeleton (coloured lines) follows the drawing much less closely: its legs are the "
            "prior's (the pose descriptor retargets only the upper body), and the captured walk never lifts a knee "
            "as high as this character does, so in frames 2, 5 and 10 the skeleton's near leg runs nearly straight "
            "down from the hip while the drawn thigh points forward. Its arms take the drawn directions but keep the "
            "prior's lengths, so in frames 0, 3 and 12 a forearm line ends well beyond the drawn hand. The near-side "
            "limbs (orange) and far-side limbs (blue) are mostly on the sides the artist's layers give them; the "
            "depth plot shows the few frames where a pair swaps (the knees and wrists at frame 2, for example)."
        ),
    },
}
