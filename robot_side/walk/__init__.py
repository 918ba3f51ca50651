"""The walk domain (thesis chapter 4): the walk cycle model and its corrections."""
