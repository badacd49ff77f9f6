"""Studies of the engine itself: ``bench`` (speed), ``accuracy`` (error against run time for
each scheme) and ``stability`` (stiff and extreme cases)."""
