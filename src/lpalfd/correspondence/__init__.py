"""Human <-> robot correspondences (paper Section 4.2): posture mapping, motor babbling,
workspace alignment and the biased human IK that pairs them."""
