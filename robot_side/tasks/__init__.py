"""Task domains on the M+C core: ball dribbling (thesis ch. 5), obstacle avoidance (ch. 6, 7)."""
