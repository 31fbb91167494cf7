"""Intrinsic rewards: Ask & Explore answer flips (paper eq. 1, Algorithm 1), ICM, RND, and the
normalisation they share."""
