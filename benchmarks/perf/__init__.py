"""The scripts behind the README's speed tables."""
