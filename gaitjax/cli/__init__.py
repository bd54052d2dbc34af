"""The commands and what they share: one-line errors, number readers, video options."""
