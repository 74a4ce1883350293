"""ftc-plant: a pymunk simulator of differential-drive robots that speaks the ftc protocol."""
