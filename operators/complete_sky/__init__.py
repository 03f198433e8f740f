"""Sky completion: the All Sky Model, the solar position, and the completion of the sky image."""
