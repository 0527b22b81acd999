"""PyBullet grasp evaluator (ACRONYM protocol). Knows nothing about methods: input is an
object and a batch of 4x4 grasp poses, output is one verdict per grasp."""
