# A recorder's acknowledgement to its run's optimizer, on /es/run/<run token>/recorded (latched).
# The optimizer holds its first generation until the recorder has written it, and keeps each
# completed generation's messages in the run directory until the recorder says they are on disk,
# so that a run killed and resumed re-sends what the bag missed.

string run_id                     # the run this recorder records
int64 generation                  # latest Generation of the run written to the bag (-1: none yet)
int64 completed                   # latest generation whose stats are on disk in the bag (-1: none)
uint8[] signature                 # HMAC-SHA256 under the shared secret (docs/security.md); empty without
