"""How far the numbers can be trusted: the MG side's Nash gap (learned best responses), the MMDP side against cooperative references, and what the report says of both."""
