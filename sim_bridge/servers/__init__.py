"""Simulated robots' own servers: NAOqi (``qi``) and LoLA, over the PyBullet Nao."""
