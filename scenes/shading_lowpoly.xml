<!-- shading_lowpoly: the level-1 icosphere (80 faces) under `whitted` with $shading = phong | gouraud | flat; compare with scenes/shading_reference.xml.
     Needs mi_local.register(); e.g. mi.load_file("scenes/shading_lowpoly.xml", shading="gouraud").
     The mesh is written by `python -m mi_local.meshgen`. -->
<scene version="3.0.0">
    <default name="spp" value="4"/>
    <default name="res" value="128"/>
    <default name="shading" value="phong"/>

    <integrator type="whitted">
        <rgb name="ambient" value="0.05, 0.05, 0.05"/>
        <string name="shading" value="$shading"/>
    </integrator>

    <sensor type="perspective">
        <float name="fov" value="30"/>
        <transform name="to_world">
            <lookat origin="0, 0, 5" target="0, 0, 0" up="0, 1, 0"/>
        </transform>
        <sampler type="independent">
            <integer name="sample_count" value="$spp"/>
        </sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <string name="pixel_format" value="rgba"/>
            <rfilter type="box"/>
        </film>
    </sensor>

    <emitter type="d3dpoint">
        <point name="position" value="3, 3, 4"/>
        <rgb name="intensity" value="30, 30, 30"/>
    </emitter>

    <shape type="ply">
        <string name="filename" value="meshes/icosphere_1.ply"/>
        <bsdf type="phong">
            <rgb name="diffuse_reflectance" value="0.6, 0.5, 0.4"/>
            <float name="specular_reflectance" value="0.3"/>
            <float name="exponent" value="30"/>
        </bsdf>
    </shape>
</scene>
