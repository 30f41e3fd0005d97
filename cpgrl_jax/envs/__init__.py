"""Task environments (Brax API over MJX)."""
