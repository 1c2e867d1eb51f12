# A rigid transform: a translation, then a rotation.
Vector3 translation
Quaternion rotation
