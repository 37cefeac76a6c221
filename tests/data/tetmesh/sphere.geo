SetFactory("OpenCASCADE");
Sphere(1) = {0, 0, 0, 1.0};
Mesh.CharacteristicLengthMax = 0.45;
Mesh.CharacteristicLengthMin = 0.45;
