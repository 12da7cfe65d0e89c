"""The league: every controller through a fixed, versioned suite, scored and ranked."""
