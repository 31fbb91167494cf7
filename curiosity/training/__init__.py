"""PPO training with Ask & Explore, ICM, RND or no bonus (stable-baselines3, extended)."""
