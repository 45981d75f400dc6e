"""Received-frame accounting from the 8-bit MAVLink sequence number.

A MAVLink sender increments ``seq`` by one per frame, modulo 256. Seen from the receiver, a frame
whose ``seq`` is 1 to 127 ahead of the newest one seen so far is new (the numbers in between are
missing for now); 0 ahead is a duplicate of the newest; 128 to 255 ahead is, modulo 256, a frame
from the past: a late (reordered) frame if its number is still missing, else a duplicate. A late
frame takes back the drop it had been counted as, so ``lost`` counts only frames that never
came. Missing numbers older than :data:`WINDOW` are final.
"""

WINDOW = 128


class SeqTracker:
    """Counts lost, duplicated and reordered frames of one sender.

    Attributes
    ----------
    received : frames seen (duplicates included).
    lost : frames missing so far (reordered frames that arrived later are not counted).
    duplicates : frames whose ``seq`` was seen already.
    reordered : frames that arrived after a newer one.
    """

    def __init__(self):
        self.reset()
        self.received = 0
        self.lost = 0
        self.duplicates = 0
        self.reordered = 0

    def reset(self):
        """Forget the sequence (a rebooted sender starts again); the counters are kept."""
        self.newest = None
        self.missing = set()

    def update(self, seq):
        """Account for one frame with sequence number ``seq`` (0..255); return its kind.

        Returns
        -------
        str
            'first', 'new', 'duplicate' or 'late'.
        """
        seq = int(seq) & 0xFF
        self.received += 1
        if self.newest is None:
            self.newest = seq
            return 'first'
        ahead = (seq - self.newest) % 256
        if ahead == 0:
            self.duplicates += 1
            return 'duplicate'
        if ahead < WINDOW:
            for k in range(1, ahead):
                self.missing.add((self.newest + k) % 256)
            self.lost += ahead - 1
            self.newest = seq
            # Numbers WINDOW or more behind can no longer be told from new ones: final.
            self.missing = {m for m in self.missing if (self.newest - m) % 256 < WINDOW}
            return 'new'
        if seq in self.missing:
            self.missing.discard(seq)
            self.lost -= 1
            self.reordered += 1
            return 'late'
        self.duplicates += 1
        return 'duplicate'
