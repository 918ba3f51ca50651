"""The thesis's experiments as commands: walk (fig. 4.17), world, teacher, dribble, obstacle, and their jobs and statistics."""
